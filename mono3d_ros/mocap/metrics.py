"""Evaluation metrics of thesis 5.4.2 (all in mm except the non-collision fraction).

- PJE / V2V: mean per-joint / per-vertex Euclidean error, global (camera frame), no alignment.
- p-PJE / p-V2V: the same after similarity Procrustes alignment (rotation, translation, uniform scale) of the
  prediction to the ground truth (the code has no Procrustes routine: this is the standard PA alignment).
- Non-collision score: fraction of body vertices not inside the scene.  Inside test: the nearest scene vertex's
  normal test (s - v) . n_s > 0 (MoCapDeform's collision check), counted only within ``max_depth_m`` of the
  surface so points far behind a wall (outside the room) are not "inside" the furniture; works on open room meshes
  where ray parity would not.
- Scene-deformation error: mean distance of the scene vertices that moved in either the prediction or the ground
  truth (by more than ``moved_m``) to their ground-truth positions.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from mono3d_ros.mocap.scene import behind_surface


def mean_error_mm(pred: np.ndarray, gt: np.ndarray) -> float:
    return float(np.linalg.norm(np.asarray(pred) - np.asarray(gt), axis=-1).mean() * 1000.0)


def procrustes(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """``pred`` (N, 3) aligned to ``gt`` by the least-squares similarity transform (Umeyama)."""
    pred, gt = np.asarray(pred, np.float64), np.asarray(gt, np.float64)
    mp, mg = pred.mean(0), gt.mean(0)
    P, G = pred - mp, gt - mg
    U, S, Vt = np.linalg.svd(G.T @ P)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    scale = np.trace(np.diag(S) @ D) / np.square(P).sum()
    return scale * P @ R.T + mg


def pa_error_mm(pred: np.ndarray, gt: np.ndarray) -> float:
    return mean_error_mm(procrustes(pred, gt), gt)


def non_collision(body_vertices: np.ndarray, scene_vertices: np.ndarray, scene_normals: np.ndarray,
                  max_depth_m: float = 0.3, tree: cKDTree | None = None) -> float:
    """Fraction of body vertices not inside the scene (normal test at the nearest scene vertex)."""
    tree = tree or cKDTree(scene_vertices)
    dist, idx = tree.query(body_vertices)
    inside = behind_surface(body_vertices, scene_vertices[idx], scene_normals[idx]) & (dist < max_depth_m)
    return float(1.0 - inside.mean())


def deformation_error_mm(pred: np.ndarray, gt: np.ndarray, rest: np.ndarray, moved_m: float = 0.002
                         ) -> tuple[float, float]:
    """(error of ``pred``, error of leaving the scene undeformed) over the vertices moved in pred or gt."""
    moved = (np.linalg.norm(gt - rest, axis=1) > moved_m) | (np.linalg.norm(pred - rest, axis=1) > moved_m)
    if not moved.any():
        return 0.0, 0.0
    return mean_error_mm(pred[moved], gt[moved]), mean_error_mm(rest[moved], gt[moved])
