"""Dense, watertight primitives with a scan-like vertex spacing (the furniture of the indoor world is built from them).

A scanned scene has roughly uniform vertex spacing, and the MoCap stage-3 deformation moves vertices, so a
box must be a regular grid on each side (12 triangles would not bend).  Neighbouring sides share the
vertices of their common edge, so the mesh stays closed when vertices move.
"""
from __future__ import annotations

import numpy as np
import trimesh


def _grid_face(origin: np.ndarray, axis_u: np.ndarray, axis_v: np.ndarray, nu: int, nv: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """A (nu+1) x (nv+1) vertex grid spanning ``origin + [0,1] axis_u + [0,1] axis_v``, faces wound u x v."""
    s, t = np.meshgrid(np.linspace(0.0, 1.0, nu + 1), np.linspace(0.0, 1.0, nv + 1), indexing="ij")
    vertices = origin + s.reshape(-1, 1) * axis_u + t.reshape(-1, 1) * axis_v
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return vertices, faces


def grid_box(extents: tuple[float, float, float], spacing: float) -> trimesh.Trimesh:
    """Closed axis-aligned box of full ``extents`` centred at the origin, edges no longer than ``spacing``."""
    ext = np.asarray(extents, dtype=np.float64)
    if spacing <= 0 or np.any(ext <= 0):
        raise ValueError(f"box needs positive extents and spacing, got {extents}, {spacing}")
    n = np.maximum(1, np.ceil(ext / spacing).astype(int))
    half = ext / 2.0
    parts_v, parts_f, offset = [], [], 0
    for axis in range(3):  # the two sides normal to ``axis``
        u_axis, v_axis = (axis + 1) % 3, (axis + 2) % 3
        for sign in (-1.0, 1.0):
            origin = -half.copy()
            origin[axis] = sign * half[axis]
            eu = np.zeros(3)
            eu[u_axis] = ext[u_axis]
            ev = np.zeros(3)
            ev[v_axis] = ext[v_axis]
            v, f = _grid_face(origin, eu, ev, n[u_axis], n[v_axis])
            if sign < 0:
                f = f[:, ::-1]
            parts_v.append(v)
            parts_f.append(f + offset)
            offset += len(v)
    mesh = trimesh.Trimesh(np.concatenate(parts_v), np.concatenate(parts_f), process=False)
    mesh.merge_vertices(digits_vertex=6)
    return mesh


def dense_ellipsoid(radii: tuple[float, float, float], spacing: float, flatten_below: float | None = None
                    ) -> trimesh.Trimesh:
    """Ellipsoid centred at the origin with edges of about ``spacing``; ``flatten_below`` clips z (a beanbag's base)."""
    radii_arr = np.asarray(radii, dtype=np.float64)
    subdivisions = 1
    while subdivisions < 7:
        sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
        if sphere.edges_unique_length.mean() * radii_arr.max() <= spacing:
            break
        subdivisions += 1
    vertices = np.asarray(sphere.vertices) * radii_arr
    if flatten_below is not None:
        vertices[:, 2] = np.maximum(vertices[:, 2], flatten_below)
    return trimesh.Trimesh(vertices, np.asarray(sphere.faces), process=False)


def bulge_top(mesh: trimesh.Trimesh, height: float) -> trimesh.Trimesh:
    """Raise the upper side of a box-like cushion into a soft dome of ``height`` (zero at its rim)."""
    v = np.asarray(mesh.vertices).copy()
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre, half = (lo + hi) / 2.0, (hi - lo) / 2.0
    rel = np.abs(v[:, :2] - centre[:2]) / np.maximum(half[:2], 1e-9)
    profile = (1.0 - rel[:, 0] ** 4) * (1.0 - rel[:, 1] ** 4)
    top = v[:, 2] > hi[2] - 1e-6
    v[top, 2] += height * profile[top]
    return trimesh.Trimesh(v, np.asarray(mesh.faces), process=False)


def grid_rectangle(origin: tuple[float, float, float], axis_u: tuple[float, float, float],
                   axis_v: tuple[float, float, float], spacing: float) -> trimesh.Trimesh:
    """One-sided rectangle ``origin + [0,1] axis_u + [0,1] axis_v`` (normal = u x v), edges <= ``spacing``."""
    eu, ev = np.asarray(axis_u, dtype=np.float64), np.asarray(axis_v, dtype=np.float64)
    nu = max(1, int(np.ceil(np.linalg.norm(eu) / spacing)))
    nv = max(1, int(np.ceil(np.linalg.norm(ev) / spacing)))
    vertices, faces = _grid_face(np.asarray(origin, dtype=np.float64), eu, ev, nu, nv)
    return trimesh.Trimesh(vertices, faces, process=False)
