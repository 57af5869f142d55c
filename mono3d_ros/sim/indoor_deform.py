"""Ground-truth deformation of soft furniture under bodies: Gaussian falloff of the penetration depth.

Deliberately *not* ARAP (the MoCap stage 3 solver), so recovering it is a real test.  Each deformable scene
vertex k moves inwards along its rest normal by a depth ``D_k``.  A body vertex b lying behind the surface
(``(b - s) . n_s < 0`` for each of its 4 nearest deformed scene vertices s; the shallowest one counts, which
keeps points near a cushion's edge from being judged against the wrong side) by ``e_b`` demands that s sink by
``D_s + e_b``; that demand spreads over the same furniture instance with a Gaussian of the Euclidean rest
distance, ``D_k >= (D_s + e_b) exp(-|x_k - x_s|^2 / (2 sigma^2))`` (the envelope of the demands, like a foam
that dents under each point of the body and is smooth around it).  A few passes against the deformed surface
remove what the previous pass left (depths measured along the push directions, so the passes cannot feed back
through turning normals); compression is capped at ``max_depth``.  Rigid classes never move.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from mono3d_ros.sim.indoor_config import DeformConfig
from mono3d_ros.sim.indoor_scene import IndoorScene

_TOLERANCE = 1e-3  # penetrations below 1 mm are left alone
_SAMPLES = 4  # nearest surface vertices a body vertex must lie behind to count as inside


@dataclass
class Deformation:
    """Deformed room-frame vertices (V, 3) of the whole scene and the per-vertex sink depth (V,)."""

    vertices: np.ndarray
    depth: np.ndarray

    @property
    def moved(self) -> np.ndarray:
        """Indices of the vertices that moved."""
        return np.flatnonzero(self.depth > 0)


class SoftFurniture:
    """The deformable part of a scene with the lookup structures reused every frame."""

    def __init__(self, scene: IndoorScene, cfg: DeformConfig) -> None:
        self.scene, self.cfg = scene, cfg
        self.index = np.flatnonzero(scene.deformable_mask)
        local = np.full(len(scene.vertices), -1)
        local[self.index] = np.arange(len(self.index))
        self.faces = local[scene.faces[scene.deformable_mask[scene.faces].all(axis=1)]]
        self.rest = scene.vertices[self.index]
        self.normals = self.surface_normals(self.rest)
        self.instances = scene.instances[self.index]
        self.tree = cKDTree(self.rest)

    def surface_normals(self, points: np.ndarray) -> np.ndarray:
        """Area-weighted unit vertex normals of the deformable surface with its vertices at ``points``."""
        a, b, c = (points[self.faces[:, i]] for i in range(3))
        face = np.cross(b - a, c - a)
        n = len(points)
        normals = np.stack([sum(np.bincount(self.faces[:, i], face[:, k], n) for i in range(3)) for k in range(3)], 1)
        return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)

    def penetration(self, vertices: np.ndarray, bodies: np.ndarray, normals: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
        """(depth behind the deformable surface, nearest deformable vertex) of each body vertex; the scene is given
        by all its ``vertices`` (deformed).  Depth is measured along ``normals`` (per deformable vertex, e.g. the
        push directions) or the normals recomputed on ``vertices``.  Depth <= 0 means outside."""
        points = vertices[self.index]
        normals = self.surface_normals(points) if normals is None else normals
        depth = np.full(len(bodies), -np.inf)
        nearest = np.full(len(bodies), -1)
        lo, hi = self.rest.min(axis=0) - 0.2, self.rest.max(axis=0) + 0.2
        near = np.flatnonzero(np.all((bodies >= lo) & (bodies <= hi), axis=1))
        dist, found = cKDTree(points).query(bodies[near], k=_SAMPLES, distance_upper_bound=0.2)
        valid = np.isfinite(dist).all(axis=1)
        near, found = near[valid], found[valid]
        behind = -((bodies[near, None] - points[found]) * normals[found]).sum(axis=2)  # (N, k)
        pick = behind.argmin(axis=1)  # inside only if behind every nearby surface sample (edges of boxes)
        rows = np.arange(len(near))
        depth[near] = behind[rows, pick]
        nearest[near] = found[rows, pick]
        return depth, nearest


    def deform(self, bodies: np.ndarray) -> Deformation:
        """Deformed scene for the body vertices ``bodies`` (N, 3) of all people of a frame (room frame)."""
        sink = np.zeros(len(self.index))
        vertices = self.scene.vertices.copy()
        if len(self.index) == 0 or len(bodies) == 0:
            return Deformation(vertices, np.zeros(len(vertices)))
        reach = 3.0 * self.cfg.sigma
        for _ in range(self.cfg.iterations):
            depth, nearest = self.penetration(vertices, bodies, self.normals)
            inside = depth > _TOLERANCE
            if not inside.any():
                break
            best = np.zeros(len(self.index))  # the largest demand per scene vertex
            np.maximum.at(best, nearest[inside], sink[nearest[inside]] + depth[inside])
            sources = np.flatnonzero(best > 0)
            pairs = cKDTree(self.rest[sources]).sparse_distance_matrix(self.tree, reach, output_type="coo_matrix")
            src = np.concatenate([sources[pairs.row], sources])  # each source also acts on itself
            dst = np.concatenate([pairs.col, sources])
            dist = np.concatenate([pairs.data, np.zeros(len(sources))])
            value = np.minimum(best[src] * np.exp(-0.5 * (dist / self.cfg.sigma) ** 2), self.cfg.max_depth)
            keep = (self.instances[src] == self.instances[dst]) & (value > sink[dst])
            np.maximum.at(sink, dst[keep], value[keep])
            vertices[self.index] = self.rest - sink[:, None] * self.normals
        full = np.zeros(len(vertices))
        full[self.index] = sink
        return Deformation(vertices, full)


def contacts(bodies: np.ndarray, scene_vertices: np.ndarray, scene_normals: np.ndarray, distance: float,
             lateral: float) -> np.ndarray:
    """Boolean (N,) of body vertices within ``distance`` of the scene surface (point-to-plane distance to the
    nearest scene vertex, which must lie within ``lateral``: the coarsest vertex spacing)."""
    dist, nearest = cKDTree(scene_vertices).query(bodies, distance_upper_bound=lateral)
    near = np.isfinite(dist)
    plane = np.full(len(bodies), np.inf)
    offset = bodies[near] - scene_vertices[nearest[near]]
    plane[near] = np.abs((offset * scene_normals[nearest[near]]).sum(axis=1))
    return plane <= distance
