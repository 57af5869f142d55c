"""The pre-scanned scene mesh in the camera frame, with per-vertex labels and the queries the stages need."""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
import trimesh
from pykdtree.kdtree import KDTree

from mono3d_ros.labels import INDOOR_CLASSES, INDOOR_DEFORMABLE, INDOOR_ID


class VertexTree:
    """Nearest-vertex queries (pykdtree: the same neighbours and distances as scipy's cKDTree, measured 4-6x
    faster on the MoCap stages' queries, tree builds included).  Its OpenMP threads follow ``threadpoolctl``."""

    def __init__(self, vertices: np.ndarray) -> None:
        self.data = np.ascontiguousarray(vertices, dtype=np.float64)
        self.n = len(self.data)
        self._tree = KDTree(self.data)

    def query(self, points: np.ndarray, distance_upper_bound: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """(distances, int64 indices) of each point's nearest vertex, as ``cKDTree.query``: points with no vertex
        within ``distance_upper_bound`` get distance inf and index ``n``."""
        bound = float(distance_upper_bound) if np.isfinite(distance_upper_bound) else None
        d, i = self._tree.query(np.ascontiguousarray(points, dtype=np.float64), distance_upper_bound=bound)
        return d, i.astype(np.int64)


@dataclass
class SceneMesh:
    """vertices (N, 3) camera frame, faces (F, 3), labels (N,) ids of ``INDOOR_CLASSES``; ``deformable`` names."""

    vertices: np.ndarray
    faces: np.ndarray
    labels: np.ndarray
    deformable: tuple[str, ...] = INDOOR_DEFORMABLE

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=np.float64)
        self.faces = np.asarray(self.faces, dtype=np.int64)
        self.labels = np.asarray(self.labels, dtype=np.int64)
        if len(self.labels) != len(self.vertices):
            raise ValueError(f"{len(self.labels)} labels for {len(self.vertices)} scene vertices")
        unknown = set(self.deformable) - set(INDOOR_CLASSES)
        if unknown:
            raise ValueError(f"unknown deformable classes {sorted(unknown)}; known: {INDOOR_CLASSES}")

    @cached_property
    def mesh(self) -> trimesh.Trimesh:
        """trimesh view (embree ray queries when embreex is installed)."""
        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    @cached_property
    def tree(self) -> VertexTree:
        return VertexTree(self.vertices)

    @cached_property
    def normals(self) -> np.ndarray:
        return np.array(self.mesh.vertex_normals, dtype=np.float64)

    @cached_property
    def is_deformable(self) -> np.ndarray:
        return np.isin(self.labels, [INDOOR_ID[c] for c in self.deformable])

    @cached_property
    def adjacency(self) -> sp.csr_matrix:
        """Symmetric vertex adjacency (N, N) of the mesh edges."""
        e = self.mesh.edges_unique
        n = len(self.vertices)
        a = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
        return (a + a.T).tocsr()

    def rings(self, seeds: np.ndarray, k: int) -> np.ndarray:
        """Boolean (N,) mask of the vertices within ``k`` edge rings of the seed vertices."""
        mask = np.zeros(len(self.vertices), dtype=bool)
        mask[seeds] = True
        for _ in range(k):
            mask = mask | (self.adjacency @ mask.astype(np.float64) > 0)
        return mask

    def up(self) -> np.ndarray:
        """Unit 'up' direction: mean normal of the floor vertices; camera -y when the scene has no floor label."""
        floor = self.labels == INDOOR_ID["floor"]
        if floor.any():
            n = self.normals[floor].mean(0)
            if np.linalg.norm(n) > 1e-6:
                return n / np.linalg.norm(n)
        return np.array([0.0, -1.0, 0.0])

    def deformed(self, vertices: np.ndarray) -> "SceneMesh":
        """The same scene with new vertex positions (topology and labels kept).  Where only a region moved (a
        deformation), the normals are recomputed around it only: trimesh's angle-weighted normals of the vertices of
        the faces at the moved vertices, from all of their faces, the rest copied (a full recomputation on a room
        of 70k faces cost 29 ms per deformation, this 7 ms)."""
        out = SceneMesh(vertices, self.faces, self.labels, self.deformable)
        moved = np.zeros(len(self.vertices), dtype=bool)
        moved[(out.vertices != self.vertices).any(1)] = True
        if moved.sum() < len(moved) // 4:
            out.__dict__["normals"] = self._normals_around(out.vertices, moved)
        return out

    def _normals_around(self, vertices: np.ndarray, moved: np.ndarray) -> np.ndarray:
        """Normals of the mesh with ``vertices`` given that only the ``moved`` (N,) bool vertices differ from ours."""
        affected = np.zeros_like(moved)
        affected[self.faces[moved[self.faces].any(1)]] = True
        faces = self.faces[affected[self.faces].any(1)]
        used, local = np.unique(faces, return_inverse=True)
        normals = self.normals.copy()
        sub = trimesh.Trimesh(vertices[used], local.reshape(-1, 3), process=False).vertex_normals
        keep = affected[used]
        normals[used[keep]] = sub[keep]
        return normals


def behind_surface(points: np.ndarray, surface_points: np.ndarray, surface_normals: np.ndarray) -> np.ndarray:
    """Normal test of MoCapDeform: a point is behind (inside) the surface when (s - p) . n_s > 0."""
    return np.einsum("ij,ij->i", surface_points - points, surface_normals) > 0


@dataclass
class LocalScene:
    """The scene vertices near a body (global ``ids``), with their own small KD-tree: nearest-vertex queries of
    the optimisation steps stay cheap whatever the size of the room."""

    ids: np.ndarray
    vertices: np.ndarray
    normals: np.ndarray
    tree: VertexTree

    def nearest(self, points: np.ndarray, max_distance: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """(distances, local indices) of the nearest local vertex of each point; with ``max_distance``, points
        with no vertex that near get distance inf and index ``len(ids)`` (the KD-tree then prunes early, which
        is several times faster for body points far from the scene)."""
        return self.tree.query(points, max_distance)


def local_scene(scene: SceneMesh, points: np.ndarray, margin: float = 0.5) -> LocalScene:
    """Scene vertices inside the box of ``points`` grown by ``margin`` metres (the whole scene if none is)."""
    lo, hi = points.min(0) - margin, points.max(0) + margin
    ids = np.flatnonzero(np.all((scene.vertices >= lo) & (scene.vertices <= hi), axis=1))
    if len(ids) == 0:
        ids = np.arange(len(scene.vertices))
    return LocalScene(ids, scene.vertices[ids], scene.normals[ids], VertexTree(scene.vertices[ids]))
