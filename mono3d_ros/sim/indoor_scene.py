"""The indoor scene container: a scan-like triangle mesh with per-vertex labels, instances and normals.

Frame: the room frame (z up, floor at z = 0, metres).  Every part has its own vertices, so a vertex belongs
to exactly one furniture instance and its label is unambiguous (as in a labelled scan, e.g. PROX-E).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from mono3d_ros.labels import INDOOR_DEFORMABLE, INDOOR_ID
from mono3d_ros.sim.mesh import SceneMesh
from mono3d_ros.sim.textures import Texture


@dataclass(frozen=True)
class Furniture:
    """One furniture instance: its label, the top of its main support surface and that surface's footprint."""

    name: str
    label: int
    instance: int
    top: float  # height of the support surface (seat, mattress, table top), undeformed
    footprint: np.ndarray  # (2, 2): [[xmin, ymin], [xmax, ymax]] of the support surface
    facing: np.ndarray  # (2,) unit vector: where a person using it faces (front of a sofa, foot end of a bed)

    @property
    def centre(self) -> np.ndarray:
        return self.footprint.mean(axis=0)

    @property
    def deformable(self) -> bool:
        return self.label in DEFORMABLE_IDS


DEFORMABLE_IDS = frozenset(INDOOR_ID[name] for name in INDOOR_DEFORMABLE)


@dataclass
class IndoorScene:
    """Room-frame mesh: ``vertices`` (V, 3), ``faces`` (F, 3), per-vertex ``labels``/``instances``,
    per-face ``textures``/``colours`` for rendering, and the furniture list."""

    vertices: np.ndarray
    faces: np.ndarray
    labels: np.ndarray
    instances: np.ndarray
    textures: np.ndarray
    colours: np.ndarray
    furniture: list[Furniture] = field(default_factory=list)

    @property
    def deformable_mask(self) -> np.ndarray:
        """(V,) True on vertices of deformable classes (sofa, bed, beanbag)."""
        return np.isin(self.labels, list(DEFORMABLE_IDS))

    def vertex_normals(self, vertices: np.ndarray | None = None) -> np.ndarray:
        """Unit vertex normals (V, 3) (trimesh's angle weighting) of the mesh, or of its faces on other ``vertices``."""
        v = self.vertices if vertices is None else vertices
        mesh = trimesh.Trimesh(v, self.faces, process=False, validate=False)
        return np.asarray(mesh.vertex_normals, dtype=np.float64)

    def face_labels(self) -> np.ndarray:
        return self.labels[self.faces[:, 0]]

    def render_mesh(self, vertices: np.ndarray | None = None, face_mask: np.ndarray | None = None) -> SceneMesh:
        """The scene (or the faces in ``face_mask``) as a renderable :class:`SceneMesh`, optionally on moved vertices."""
        v = self.vertices if vertices is None else vertices
        keep = np.ones(len(self.faces), dtype=bool) if face_mask is None else face_mask
        return SceneMesh(v, self.faces[keep], self.face_labels()[keep], self.textures[keep], self.colours[keep])

    def get(self, name: str) -> Furniture:
        for item in self.furniture:
            if item.name == name:
                return item
        raise ValueError(f"no furniture named {name!r} in this room ({[f.name for f in self.furniture]})")


@dataclass
class SceneBuilder:
    """Collects labelled parts; :meth:`build` concatenates them into an :class:`IndoorScene`."""

    parts: list[tuple[trimesh.Trimesh, int, int, Texture, tuple[float, float, float]]] = field(default_factory=list)
    furniture: list[Furniture] = field(default_factory=list)
    _next_instance: int = 0

    def new_instance(self) -> int:
        self._next_instance += 1
        return self._next_instance - 1

    def add(self, mesh: trimesh.Trimesh, label: int, instance: int, texture: Texture,
            colour: tuple[float, float, float], T: np.ndarray | None = None) -> None:
        if T is not None:
            mesh = mesh.copy()
            mesh.apply_transform(T)
        self.parts.append((mesh, label, instance, texture, colour))

    def build(self) -> IndoorScene:
        vertices, faces, labels, instances, textures, colours = [], [], [], [], [], []
        offset = 0
        for mesh, label, instance, texture, colour in self.parts:
            nv, nf = len(mesh.vertices), len(mesh.faces)
            vertices.append(np.asarray(mesh.vertices, dtype=np.float64))
            faces.append(np.asarray(mesh.faces, dtype=np.int64) + offset)
            labels.append(np.full(nv, label, np.uint8))
            instances.append(np.full(nv, instance, np.int32))
            textures.append(np.full(nf, int(texture), np.uint8))
            colours.append(np.tile(np.asarray(colour, np.float32), (nf, 1)))
            offset += nv
        return IndoorScene(np.concatenate(vertices), np.concatenate(faces), np.concatenate(labels),
                           np.concatenate(instances), np.concatenate(textures), np.concatenate(colours),
                           list(self.furniture))
