"""SSCBench-style semantic voxel ground truth in the front camera's frame, with FOV/visibility masks.

Grid frame (IMPLEMENTATION_NOTES §2.5-2.6, SSCBench convention): x forward, y left, z up, rigidly attached
to the front camera (so it tilts with the camera's pitch) with its origin at the camera centre:
``p_cam = R_CAM_GRID @ p_grid`` (optical z = grid x, optical x = -grid y, optical y = -grid z).  SSCBench
puts the grid in the Velodyne frame (KITTI: 1.73 m above the road); we use the camera centre instead, so a
camera at h = 1.65 m sees the road at grid z = -1.65 (index 1).  Voxel (i, j, k) spans
``ORIGIN + 0.2 * [i, i+1) x [j, j+1) x [k, k+1)`` with ORIGIN = (0, -25.6, -2) m: 256 x 256 x 32 voxels,
51.2 x 51.2 x 6.4 m, index order [x, y, z].

Labels come from the meshes: surfaces are sampled densely (``density`` points per m², majority class per
voxel) and the interiors of solid objects (buildings, vehicles, tree crowns) are filled.  0 = empty.
Masks: ``fov`` = voxel centre projects inside the front image with z > 0; ``visible`` = in the FOV and not
behind the observed surface at that pixel (centre z <= depth + half a voxel diagonal), i.e. observable.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.sim.mesh import SceneMesh, Solid

VOXEL_SIZE = 0.2
GRID_SHAPE = (256, 256, 32)
GRID_ORIGIN = np.array([0.0, -25.6, -2.0])
R_CAM_GRID = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


@dataclass
class VoxelGrid:
    """``labels`` uint8 (256, 256, 32), ``fov`` and ``visible`` bool masks of the same shape."""

    labels: np.ndarray
    fov: np.ndarray
    visible: np.ndarray


def voxel_centres_grid() -> np.ndarray:
    """Centres (256, 256, 32, 3) in the grid frame."""
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in GRID_SHAPE], indexing="ij"), axis=-1)
    return GRID_ORIGIN + (idx + 0.5) * VOXEL_SIZE


def grid_to_cam(points_grid: np.ndarray) -> np.ndarray:
    return points_grid @ R_CAM_GRID.T


def cam_to_grid(points_cam: np.ndarray) -> np.ndarray:
    return points_cam @ R_CAM_GRID


def grid_index(points_grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Integer voxel indices (N, 3) of grid-frame points and a mask of those inside the grid."""
    ijk = np.floor((points_grid - GRID_ORIGIN) / VOXEL_SIZE).astype(np.int64)
    inside = ((ijk >= 0) & (ijk < np.array(GRID_SHAPE))).all(axis=1)
    return ijk, inside


def _surface_points(mesh: SceneMesh, lo: np.ndarray, hi: np.ndarray, density: float,
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random points (area-weighted) and their labels on the faces whose bounds overlap [lo, hi]."""
    tri = mesh.vertices[mesh.faces]
    overlap = ((tri.max(axis=1) >= lo) & (tri.min(axis=1) <= hi)).all(axis=1)
    tri = tri[overlap]
    labels = mesh.labels[overlap]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    count = rng.poisson(area * density) + 1
    face = np.repeat(np.arange(len(tri)), count)
    a, b = rng.random((2, len(face)))
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    t = tri[face]
    points = t[:, 0] + a[:, None] * (t[:, 1] - t[:, 0]) + b[:, None] * (t[:, 2] - t[:, 0])
    return points, labels[face]


def _majority(flat_index: np.ndarray, labels: np.ndarray, size: int) -> np.ndarray:
    """Per voxel the most frequent label among its points (0 where none)."""
    out = np.zeros(size, dtype=np.uint8)
    if len(flat_index) == 0:
        return out
    key = flat_index * 256 + labels
    keys, counts = np.unique(key, return_counts=True)
    voxel = keys // 256
    order = np.lexsort((counts, voxel))  # last entry per voxel has the highest count
    last = np.r_[voxel[order][1:] != voxel[order][:-1], True]
    out[voxel[order][last]] = (keys[order][last] % 256).astype(np.uint8)
    return out


def voxelize(meshes: list[SceneMesh], solids: list[Solid], T_world_cam: np.ndarray, camera: PinholeCamera,
             depth: np.ndarray, rng: np.random.Generator, density: float = 300.0) -> VoxelGrid:
    """Ground-truth voxel grid of the front camera at pose ``T_world_cam`` (optical -> world)."""
    T_world_grid = T_world_cam.copy()
    T_world_grid[:3, :3] = T_world_cam[:3, :3] @ R_CAM_GRID
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)]) * np.array(GRID_SHAPE)
    corners = (GRID_ORIGIN + corners * VOXEL_SIZE) @ T_world_grid[:3, :3].T + T_world_grid[:3, 3]
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    size = int(np.prod(GRID_SHAPE))
    R_gw, t_gw = T_world_grid[:3, :3].T, -T_world_grid[:3, :3].T @ T_world_grid[:3, 3]

    points, labels = zip(*[_surface_points(m, lo, hi, density, rng) for m in meshes if m.num_faces])
    ijk, inside = grid_index(np.concatenate(points) @ R_gw.T + t_gw)
    flat = np.ravel_multi_index(ijk[inside].T, GRID_SHAPE)
    grid = _majority(flat, np.concatenate(labels)[inside], size)

    centres = voxel_centres_grid().reshape(-1, 3)
    for solid in solids:
        b = solid.world_bounds()
        if (b[1] < lo).any() or (b[0] > hi).any():
            continue
        local = np.array([[x, y, z] for x in b[:, 0] for y in b[:, 1] for z in b[:, 2]]) @ R_gw.T + t_gw
        i0 = np.clip(np.floor((local.min(0) - GRID_ORIGIN) / VOXEL_SIZE).astype(int), 0, GRID_SHAPE)
        i1 = np.clip(np.ceil((local.max(0) - GRID_ORIGIN) / VOXEL_SIZE).astype(int), 0, GRID_SHAPE)
        if (i1 <= i0).any():
            continue
        sub = np.stack(np.meshgrid(*[np.arange(a, c) for a, c in zip(i0, i1)], indexing="ij"), -1).reshape(-1, 3)
        flat_sub = np.ravel_multi_index(sub.T, GRID_SHAPE)
        world = centres[flat_sub] @ T_world_grid[:3, :3].T + T_world_grid[:3, 3]
        fill = solid.contains(world) & (grid[flat_sub] == 0)
        grid[flat_sub[fill]] = solid.label

    fov, visible = visibility_masks(camera, depth)
    return VoxelGrid(grid.reshape(GRID_SHAPE), fov, visible)


def visibility_masks(camera: PinholeCamera, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(fov, visible) masks of the grid for the front camera and its z-depth image (NaN = sky)."""
    cam = grid_to_cam(voxel_centres_grid().reshape(-1, 3))
    uv, z = camera.project(cam)
    u, v = np.rint(uv[:, 0]), np.rint(uv[:, 1])
    fov = (z > 0) & (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
    surface = np.full(len(z), np.inf)
    ui, vi = u[fov].astype(np.int64), v[fov].astype(np.int64)
    d = depth[vi, ui]
    surface[fov] = np.where(np.isfinite(d), d, np.inf)
    visible = fov & (z <= surface + VOXEL_SIZE * np.sqrt(3) / 2)
    return fov.reshape(GRID_SHAPE), visible.reshape(GRID_SHAPE)
