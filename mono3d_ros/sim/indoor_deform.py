"""Ground-truth deformation of soft furniture under bodies: Gaussian falloff of the penetration depth.

Deliberately *not* ARAP (the MoCap stage 3 solver), so recovering it is a real test.  Each deformable
scene vertex k moves inwards along its rest normal by a depth ``D_k``.  A body vertex b lying behind the
surface (``(b - s) . n_s < 0`` with s its nearest deformed scene vertex) by ``e_b`` demands that s sink by
``D_s + e_b``; that demand spreads over the same furniture instance with a Gaussian of the Euclidean rest
distance, ``D_k >= (D_s + e_b) exp(-|x_k - x_s|^2 / (2 sigma^2))`` (the envelope of the demands, like a foam
that dents under each point of the body and is smooth around it).  A few passes against the deformed
surface remove what the previous pass left; compression is capped at ``max_depth``.  Rigid classes never move.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from mono3d_ros.sim.indoor_config import DeformConfig
from mono3d_ros.sim.indoor_scene import IndoorScene

_TOLERANCE = 1e-3  # penetrations below 1 mm are left alone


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

    def penetration(self, vertices: np.ndarray, bodies: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(depth behind the deformable surface, nearest deformable vertex) of each body vertex; the scene is given
        by all its ``vertices`` (deformed), normals are recomputed on them.  Depth <= 0 means outside."""
        points = vertices[self.index]
        normals = self.surface_normals(points)
        depth = np.full(len(bodies), -np.inf)
        nearest = np.full(len(bodies), -1)
        lo, hi = self.rest.min(axis=0) - 0.2, self.rest.max(axis=0) + 0.2
        near = np.flatnonzero(np.all((bodies >= lo) & (bodies <= hi), axis=1))
        dist, found = cKDTree(points).query(bodies[near], distance_upper_bound=0.2)
        near, found = near[np.isfinite(dist)], found[np.isfinite(dist)]
        offset = bodies[near] - points[found]
        depth[near] = -(offset * normals[found]).sum(axis=1)
        nearest[near] = found
        return depth, nearest


    def deform(self, bodies: np.ndarray) -> Deformation:
        """Deformed scene for the body vertices ``bodies`` (N, 3) of all people of a frame (room frame)."""
        sink = np.zeros(len(self.index))
        vertices = self.scene.vertices.copy()
        if len(self.index) == 0 or len(bodies) == 0:
            return Deformation(vertices, np.zeros(len(vertices)))
        reach = 3.0 * self.cfg.sigma
        for _ in range(self.cfg.iterations):
            depth, nearest = self.penetration(vertices, bodies)
            inside = depth > _TOLERANCE
            if not inside.any():
                break
            demand_at = nearest[inside]
            demand = sink[demand_at] + depth[inside]
            # keep the largest demand per scene vertex, then spread every demand with the Gaussian
            best = np.zeros(len(self.index))
            np.maximum.at(best, demand_at, demand)
            sources = np.flatnonzero(best > 0)
            pairs = cKDTree(self.rest[sources]).sparse_distance_matrix(self.tree, reach, output_type="coo_matrix")
            src, dst, dist = sources[pairs.row], pairs.col, pairs.data
            same = self.instances[src] == self.instances[dst]
            spread = best[src[same]] * np.exp(-0.5 * (dist[same] / self.cfg.sigma) ** 2)
            np.maximum.at(sink, dst[same], spread)
            np.maximum.at(sink, sources, best[sources])  # the source itself (distance 0 may be absent from pairs)
            np.minimum(sink, self.cfg.max_depth, out=sink)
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
