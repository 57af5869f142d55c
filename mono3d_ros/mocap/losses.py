"""Loss terms shared by the three MoCap stages (robustifiers in :mod:`mono3d_ros.mocap.robust`)."""
from __future__ import annotations

import numpy as np
import torch

from mono3d_ros.body.rotations import rotvec_to_rotmat
from mono3d_ros.mocap.projection import project
from mono3d_ros.mocap.robust import gmof, gmof_unscaled
from mono3d_ros.mocap.scene import LocalScene


def reprojection(keypoints_3d: torch.Tensor, target: torch.Tensor, K: torch.Tensor, rho: float = 100.0,
                 min_score: float = 0.3) -> torch.Tensor:
    """Confidence-weighted Geman-McClure reprojection energy (B,) in px^2.

    keypoints_3d (B, J, 3) camera frame; target (B, J, 3) or (J, 3) = u, v, score; scores below ``min_score`` are 0.
    """
    target = target.expand(keypoints_3d.shape[0], -1, -1) if target.dim() == 2 else target
    score = torch.where(target[..., 2] >= min_score, target[..., 2], torch.zeros_like(target[..., 2]))
    residual = project(keypoints_3d, K) - target[..., :2]
    return (score[..., None] * gmof(residual, rho)).sum((-1, -2))


def reprojection_error_px(keypoints_3d: torch.Tensor, target: torch.Tensor, K: torch.Tensor,
                          min_score: float = 0.3) -> torch.Tensor:
    """Mean pixel distance (B,) over the keypoints with score >= ``min_score``."""
    target = target.expand(keypoints_3d.shape[0], -1, -1) if target.dim() == 2 else target
    valid = (target[..., 2] >= min_score).to(keypoints_3d.dtype)
    dist = (project(keypoints_3d, K) - target[..., :2]).norm(dim=-1)
    return (valid * dist).sum(-1) / valid.sum(-1).clamp(min=1)


def orientation_change(global_orient: torch.Tensor, previous: torch.Tensor) -> torch.Tensor:
    """(B,) squared Frobenius distance of the rotation matrices (smooth, no wrap-around of the angle)."""
    both = rotvec_to_rotmat(torch.stack([global_orient, previous.to(global_orient.dtype)]))
    return (both[0] - both[1]).square().sum((-1, -2))


def seen_contact(vertices: torch.Tensor, hits: torch.Tensor, rho: float = 0.05) -> torch.Tensor:
    """E_obs: body contact vertices (M, 3) to their ray hits (M, 3), GMoF_unscaled per coordinate, averaged."""
    if len(hits) == 0:
        return vertices.new_zeros(())
    return gmof_unscaled(vertices - hits, rho).mean()


def unseen_contact(vertices: torch.Tensor, local: LocalScene, targets: torch.Tensor, rho: float = 0.05,
                   max_distance: float = np.inf) -> torch.Tensor:
    """E_un: Chamfer of the contact vertices without hits (N, 3) to the scene vertices, under GMoF_unscaled.
    Vertices with no scene vertex within ``max_distance`` count as at that distance (a bounded KD-tree query is
    several times faster; for ``max_distance`` >> ``rho`` the robust cost is saturated there, its gradient ~0)."""
    if len(vertices) == 0:
        return vertices.new_zeros(())
    dist, idx = local.nearest(vertices.detach().numpy().astype(np.float64), max_distance)
    near = np.isfinite(dist)
    d = torch.full((len(vertices),), float(max_distance), dtype=vertices.dtype)
    d[near] = (vertices[near] - targets[idx[near]]).norm(dim=-1)
    return gmof_unscaled(d, rho).mean()


def penetration(vertices: torch.Tensor, local: LocalScene, targets: torch.Tensor, target_normals: torch.Tensor,
                rho: float = 0.05, max_distance: float = np.inf) -> tuple[torch.Tensor, int]:
    """E_pen: body vertices behind the (current, deformed) scene surface by MoCapDeform's normal test
    ((s - v) . n_s > 0 for the nearest scene vertex s), their depth (s - v) . n_s under GMoF_unscaled; also the
    count.  The released code penalises the distance |s - v| instead, which on a coarsely tessellated surface
    (a floor with 25 cm between vertices) is mostly the lateral offset to the vertex: saturated, no gradient
    out of the surface; the depth along the normal is what the normal test measures.
    Vertices with no scene vertex within ``max_distance`` are not tested (for ``max_distance`` >> ``rho`` their
    robust cost is saturated and carries no gradient anyway)."""
    d, idx = local.nearest(vertices.detach().numpy().astype(np.float64), max_distance)
    near = np.flatnonzero(np.isfinite(d))
    vertices, idx = vertices[near], idx[near]
    depth = ((targets[idx] - vertices) * target_normals[idx]).sum(-1)
    inside = depth > 0
    if not bool(inside.any()):
        return vertices.new_zeros(()), 0
    return gmof_unscaled(depth[inside], rho).mean(), int(inside.sum())


def temporal(params, previous) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(translation, orientation, pose) change from the previous frame's fit, each (B,)."""
    return ((params.transl - previous.transl).square().sum(-1),
            orientation_change(params.global_orient, previous.global_orient),
            (params.body_pose - previous.body_pose).square().sum((-1, -2)))
