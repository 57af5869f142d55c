"""Triangle meshes with per-face semantic label, texture kind and base colour, and solid primitives.

Generic, shared by the driving and indoor worlds.  A world is assembled part by part with
:class:`MeshBuilder`; :class:`Solid` boxes/ellipsoids record the volume of closed objects so that voxel
ground truth can mark their interior as occupied (surfaces alone only give a shell).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from mono3d_ros.sim.textures import Texture


@dataclass
class SceneMesh:
    """Vertices (V, 3), faces (F, 3) and per-face ``labels`` (F,) uint8, ``textures`` (F,) uint8, ``colours`` (F, 3)."""

    vertices: np.ndarray
    faces: np.ndarray
    labels: np.ndarray
    textures: np.ndarray
    colours: np.ndarray

    @property
    def num_faces(self) -> int:
        return len(self.faces)

    def transformed(self, T: np.ndarray) -> "SceneMesh":
        """The same mesh with vertices mapped by the 4x4 transform ``T``."""
        v = self.vertices @ T[:3, :3].T + T[:3, 3]
        return SceneMesh(v, self.faces, self.labels, self.textures, self.colours)

    def trimesh(self) -> trimesh.Trimesh:
        """A trimesh view (no vertex merging, face order kept, so face ids index the attribute arrays)."""
        return trimesh.Trimesh(self.vertices, self.faces, process=False, validate=False)

    @staticmethod
    def concatenate(meshes: list["SceneMesh"]) -> "SceneMesh":
        """One mesh holding all faces of ``meshes`` in order."""
        if not meshes:
            return SceneMesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros(0, np.uint8),
                             np.zeros(0, np.uint8), np.zeros((0, 3), np.float32))
        offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
        return SceneMesh(
            np.concatenate([m.vertices for m in meshes]),
            np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]),
            np.concatenate([m.labels for m in meshes]),
            np.concatenate([m.textures for m in meshes]),
            np.concatenate([m.colours for m in meshes]).astype(np.float32),
        )


@dataclass(frozen=True)
class Solid:
    """A closed volume with a label: ``shape`` 'box' or 'ellipsoid' with ``half_extents`` in its local frame."""

    T_world_local: np.ndarray
    half_extents: np.ndarray
    label: int
    shape: str = "box"

    def transformed(self, T: np.ndarray) -> "Solid":
        return Solid(T @ self.T_world_local, self.half_extents, self.label, self.shape)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean mask of world points (N, 3) inside the solid."""
        T_inv = np.linalg.inv(self.T_world_local)
        local = (points @ T_inv[:3, :3].T + T_inv[:3, 3]) / self.half_extents
        if self.shape == "ellipsoid":
            return (local ** 2).sum(axis=1) <= 1.0
        return (np.abs(local) <= 1.0).all(axis=1)

    def world_bounds(self) -> np.ndarray:
        """Axis-aligned bounds (2, 3) of the solid in world coordinates."""
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * self.half_extents
        world = corners @ self.T_world_local[:3, :3].T + self.T_world_local[:3, 3]
        return np.stack([world.min(axis=0), world.max(axis=0)])


@dataclass
class MeshBuilder:
    """Collects labelled, textured parts; :meth:`build` concatenates them into one :class:`SceneMesh`."""

    parts: list[SceneMesh] = field(default_factory=list)
    solids: list[Solid] = field(default_factory=list)

    def add(self, mesh: trimesh.Trimesh, label: int, texture: Texture, colour: tuple[float, float, float],
            T: np.ndarray | None = None) -> None:
        """Add ``mesh`` (optionally moved by 4x4 ``T``) with one label, texture kind and colour for all faces."""
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        if T is not None:
            vertices = vertices @ T[:3, :3].T + T[:3, 3]
        n = len(mesh.faces)
        self.parts.append(SceneMesh(vertices, np.asarray(mesh.faces, dtype=np.int64), np.full(n, label, np.uint8),
                                    np.full(n, int(texture), np.uint8),
                                    np.tile(np.asarray(colour, np.float32), (n, 1))))

    def add_box(self, extents: tuple[float, float, float], T: np.ndarray, label: int, texture: Texture,
                colour: tuple[float, float, float], solid: bool = True) -> None:
        """An oriented box of full ``extents`` centred at ``T``'s origin; ``solid`` also records its volume."""
        self.add(trimesh.creation.box(extents=extents), label, texture, colour, T)
        if solid:
            self.solids.append(Solid(T, np.asarray(extents, dtype=np.float64) / 2.0, label))

    def add_mesh(self, other: "MeshBuilder", T: np.ndarray | None = None) -> None:
        """Add every part and solid of ``other``, moved by ``T``."""
        T = np.eye(4) if T is None else T
        self.parts.extend(p.transformed(T) for p in other.parts)
        self.solids.extend(s.transformed(T) for s in other.solids)

    def build(self) -> SceneMesh:
        return SceneMesh.concatenate(self.parts)


def pose(x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0, pitch: float = 0.0,
         roll: float = 0.0) -> np.ndarray:
    """4x4 transform: rotation yaw (about z) * pitch (about y) * roll (about x), then translation."""
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    T = np.eye(4)
    T[:3, :3] = (np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
                 @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
                 @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]]))
    T[:3, 3] = (x, y, z)
    return T
