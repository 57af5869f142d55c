"""Dense semantic occupancy on a voxel grid from one encoded image (SSCBench geometry by default).

Grid frame (SSCBench / Velodyne axes, placed at the camera): x forward, y left, z up; index order
[x, y, z]; voxel ``(i, j, k)`` has its centre at ``origin + (ijk + 0.5) * voxel_size``.  ``grid_to_camera``
maps grid-frame metres into the camera's optical frame (x right, y down, z forward); the default is the
pure axis change, i.e. the grid is expressed in the front camera's frame, as the simulator's voxel
ground truth.  Only voxels whose centre projects into the image with z > 0 (the frustum, which is also
SSCBench's FOV mask) are queried; the others are empty with density 0.

Queries are laid out as windows of ``attention_window`` consecutive voxels along the grid axis closest
to the viewing direction (x for SSCBench axes), the grid counterpart of neighbouring samples along a
training ray.  Any axis convention works through ``grid_to_camera`` (e.g. identity: camera axes).  A voxel is occupied iff
``sigma >= threshold`` and its argmax class is not 0 (S4C: sky/empty classes count as free).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.occupancy.model import FieldState, OccupancyNet

#: rotation taking grid axes (x fwd, y left, z up) to optical axes (x right, y down, z fwd)
GRID_TO_OPTICAL = np.array([[0, -1, 0, 0], [0, 0, -1, 0], [1, 0, 0, 0], [0, 0, 0, 1]], dtype=np.float64)


@dataclass(frozen=True)
class GridSpec:
    """Voxel grid geometry; defaults are SSCBench's 256 x 256 x 32 at 0.2 m from (0, -25.6, -2) m."""

    origin: tuple[float, float, float] = (0.0, -25.6, -2.0)
    voxel_size: float = 0.2
    shape: tuple[int, int, int] = (256, 256, 32)
    grid_to_camera: np.ndarray = field(default_factory=lambda: GRID_TO_OPTICAL.copy())

    def centres_grid(self) -> np.ndarray:
        """Voxel centres (X, Y, Z, 3) in the grid frame (metres)."""
        axes = [self.origin[a] + (np.arange(n) + 0.5) * self.voxel_size for a, n in enumerate(self.shape)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def centres_camera(self) -> np.ndarray:
        """Voxel centres (X, Y, Z, 3) in the camera's optical frame."""
        T = np.asarray(self.grid_to_camera, dtype=np.float64)
        return self.centres_grid() @ T[:3, :3].T + T[:3, 3]


def frustum_mask(spec: GridSpec, camera: PinholeCamera) -> np.ndarray:
    """Voxels (X, Y, Z) bool whose centre is in front of the camera and projects inside the image."""
    pts = spec.centres_camera().reshape(-1, 3)
    uv, z = camera.project(pts)
    inside = (z > 0) & (uv[:, 0] >= -0.5) & (uv[:, 0] < camera.width - 0.5) & \
             (uv[:, 1] >= -0.5) & (uv[:, 1] < camera.height - 0.5)
    return inside.reshape(spec.shape)


@dataclass
class GridResult:
    """Dense labels (X, Y, Z) uint8 (0 = empty), densities and argmax classes, occupied voxels' centres/labels."""

    spec: GridSpec
    threshold: float
    labels: np.ndarray             # (X, Y, Z) uint8, class where occupied else 0
    density: np.ndarray            # (X, Y, Z) float32, 0 outside the frustum
    classes: np.ndarray            # (X, Y, Z) uint8 argmax class regardless of density
    occupied_centres: np.ndarray   # (N, 3) float32, camera optical frame
    occupied_labels: np.ndarray    # (N,) uint8
    occupied_density: np.ndarray   # (N,) float32

    def labels_at(self, threshold: float) -> np.ndarray:
        """Dense labels for another density threshold (no new query)."""
        return np.where(self.density >= threshold, self.classes, 0).astype(np.uint8)


@dataclass
class _Windows:
    """Query windows of one grid: points (R, w, 3), in-frustum flags (R, w), flat [x, y, z] ids (R, w)."""

    points: torch.Tensor
    inside: torch.Tensor
    index: torch.Tensor


def _windows(spec: GridSpec, camera: PinholeCamera, window: int) -> _Windows:
    """Windows of ``window`` voxels along the grid axis closest to the viewing direction that touch the
    frustum, in the image's raster order."""
    R = np.asarray(spec.grid_to_camera, dtype=np.float64)[:3, :3]
    axis = int(np.argmax(np.abs(R[2])))  # grid axis most aligned with the optical z axis
    if spec.shape[axis] % window:
        raise ValueError(f"grid size {spec.shape[axis]} along the viewing axis must be a multiple of the "
                         f"attention window {window}")
    order = [a for a in range(3) if a != axis] + [axis]
    fov = frustum_mask(spec, camera).transpose(order).reshape(-1, window)
    centres = spec.centres_camera().astype(np.float32).transpose(order + [3]).reshape(-1, window, 3)
    index = np.arange(int(np.prod(spec.shape))).reshape(spec.shape).transpose(order).reshape(-1, window)
    keep = fov.any(axis=1)
    points, fov, index = centres[keep], fov[keep], index[keep]
    # raster order of each window's middle voxel: feature lookups hit nearby memory (grid_sample ~3x faster)
    uv, _ = camera.project(points[:, window // 2].astype(np.float64))
    col = np.clip(np.round(uv[:, 0]), 0, camera.width - 1)
    row = np.clip(np.round(uv[:, 1]), 0, camera.height - 1)
    raster = np.argsort(row * camera.width + col, kind="stable")
    return _Windows(torch.from_numpy(np.ascontiguousarray(points[raster])), torch.from_numpy(fov[raster]),
                    torch.from_numpy(index[raster]))


class GridQuery:
    """Precomputed query layout for one grid and camera; :meth:`__call__` runs it for one encoded image.

    ``levels`` > 1 is coarse-to-fine: the grid with ``2**(levels-1)`` times the voxel size is queried
    in full and labelled with the threshold; each finer level then queries only the windows touching
    parent voxels whose 3x3x3 neighbourhood is not uniform (an occupancy or class boundary), elsewhere
    a voxel takes its parent's density and class.  Work then grows with the surface, not the volume, of
    the scene.  It is an approximation (thin structures inside a uniform neighbourhood are lost); the
    benchmark reports its agreement with the direct query (``levels=1``).
    """

    def __init__(self, spec: GridSpec, camera: PinholeCamera, window: int = 8, chunk: int = 16384,
                 levels: int = 1) -> None:
        if levels < 1 or any(n % 2 ** (levels - 1) for n in spec.shape):
            raise ValueError(f"grid sizes {spec.shape} must be divisible by 2^(levels-1) = {2 ** (levels - 1)}")
        self.spec, self.camera, self.window, self.chunk = spec, camera, window, chunk
        self.fov = frustum_mask(spec, camera)
        self.centres = spec.centres_camera().astype(np.float32)
        self.specs = [GridSpec(spec.origin, spec.voxel_size * 2 ** k, tuple(n // 2 ** k for n in spec.shape),
                               spec.grid_to_camera) for k in range(levels)]
        self.windows = [_windows(s, camera, window) for s in self.specs]
        self.parents = []  # per level below the coarsest: flat parent id of every voxel of every window
        for k in range(levels - 1):
            ijk = np.stack(np.unravel_index(self.windows[k].index.numpy(), self.specs[k].shape), axis=-1) // 2
            flat = np.ravel_multi_index(tuple(np.moveaxis(ijk, -1, 0)), self.specs[k + 1].shape)
            self.parents.append(torch.from_numpy(flat))
        self.last_points = 0

    @property
    def num_points(self) -> int:
        """Points of a direct (single-level) query."""
        return int(self.windows[0].points.shape[0] * self.window)

    def _query(self, model: OccupancyNet, state: FieldState, win: _Windows, rows: torch.Tensor | None,
               density: torch.Tensor, classes: torch.Tensor) -> int:
        """Fill flat ``density``/``classes`` for the windows ``rows`` (all if None); returns points queried."""
        sel = torch.arange(win.points.shape[0]) if rows is None else rows
        per_chunk = max(1, self.chunk // self.window)
        for start in range(0, len(sel), per_chunk):
            r = sel[start:start + per_chunk]
            out = model.query(state, win.points[r][None])
            idx = win.index[r].reshape(-1)
            density[idx] = torch.where(win.inside[r].reshape(-1), out.sigma[0].reshape(-1), 0.0)
            classes[idx] = out.logits[0].argmax(dim=-1).to(torch.uint8).reshape(-1)
        return int(len(sel) * self.window)

    @torch.no_grad()
    def __call__(self, model: OccupancyNet, state: FieldState, threshold: float) -> GridResult:
        top = len(self.specs) - 1
        size = int(np.prod(self.specs[top].shape))
        density, classes = torch.zeros(size), torch.zeros(size, dtype=torch.uint8)
        queried = self._query(model, state, self.windows[top], None, density, classes)
        for k in range(top - 1, -1, -1):
            shape = self.specs[k + 1].shape
            lab = torch.where(density >= threshold, classes.float() + 1.0, 0.0).reshape(1, 1, *shape)
            hi = torch.nn.functional.max_pool3d(lab, 3, 1, 1)
            lo = -torch.nn.functional.max_pool3d(-lab, 3, 1, 1)
            boundary = (hi != lo).reshape(-1)
            win, parent = self.windows[k], self.parents[k]
            fine_d = torch.zeros(int(np.prod(self.specs[k].shape)))
            fine_c = torch.zeros(len(fine_d), dtype=torch.uint8)
            fine_d[win.index.reshape(-1)] = density[parent.reshape(-1)]
            fine_c[win.index.reshape(-1)] = classes[parent.reshape(-1)]
            rows = torch.nonzero(boundary[parent].any(dim=1)).reshape(-1)
            queried += self._query(model, state, win, rows, fine_d, fine_c)
            density, classes = fine_d, fine_c
        self.last_points = queried
        X, Y, Z = self.spec.shape
        density_np = density.numpy().reshape(X, Y, Z)
        classes_np = classes.numpy().reshape(X, Y, Z)
        labels = np.where(density_np >= threshold, classes_np, 0).astype(np.uint8)
        occ = labels > 0
        return GridResult(self.spec, threshold, labels, density_np, classes_np, self.centres[occ], labels[occ],
                          density_np[occ])


__all__ = ["GridSpec", "GridResult", "GridQuery", "frustum_mask", "GRID_TO_OPTICAL"]
