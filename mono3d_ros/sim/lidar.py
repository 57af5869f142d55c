"""A spinning multi-beam LiDAR (HDL-64E-like: 64 beams from +2 to -24.8 degrees, 80 m) and its projection
into a camera as a sparse z-depth image, as in the KITTI depth benchmark.

Like KITTI's annotated depth (which removes LiDAR/camera parallax outliers), returns that the camera cannot
see (more than ``tolerance`` behind the camera's own surface at that pixel) are dropped.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.sim.render import RayScene


@dataclass(frozen=True)
class LidarModel:
    beams: int = 64
    elevation_max_deg: float = 2.0
    elevation_min_deg: float = -24.8
    azimuth_step_deg: float = 0.2
    max_range: float = 80.0
    range_noise: float = 0.02  # metres (gaussian)

    def directions(self, sectors: list[tuple[float, float]] | None = None) -> np.ndarray:
        """Unit ray directions (beams*columns, 3) in the LiDAR frame (x forward, y left, z up), only the
        columns inside the azimuth ``sectors`` (centre, half width in radians) if given: rays no camera
        can see are not cast."""
        el = np.radians(np.linspace(self.elevation_max_deg, self.elevation_min_deg, self.beams))
        az = np.radians(np.arange(-180.0, 180.0, self.azimuth_step_deg))
        if sectors is not None:
            near = [np.abs(np.angle(np.exp(1j * (az - centre)))) <= half for centre, half in sectors]
            az = az[np.any(near, axis=0)]
        e, a = np.meshgrid(el, az, indexing="ij")
        return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)


def scan(scene: RayScene, T_world_lidar: np.ndarray, directions: np.ndarray, model: LidarModel,
         rng: np.random.Generator) -> np.ndarray:
    """World points (M, 3) of the returns within ``max_range`` (with range noise)."""
    dirs = directions @ T_world_lidar[:3, :3].T
    hits = scene.cast(T_world_lidar[:3, 3], dirs)
    t = hits.t[hits.hit]
    keep = t <= model.max_range
    t = t[keep] + model.range_noise * rng.standard_normal(int(keep.sum()))
    return T_world_lidar[:3, 3] + dirs[hits.hit][keep] * t[:, None]


def sparse_depth(points_world: np.ndarray, camera: PinholeCamera, T_world_cam: np.ndarray,
                 dense_depth: np.ndarray | None = None, tolerance: float = 0.05) -> np.ndarray:
    """Sparse z-depth image (H, W) float32, NaN without a return; nearest return wins per pixel.

    With ``dense_depth``, returns farther than ``(1 + tolerance) * dense + 0.1`` m are dropped (occluded
    from the camera's viewpoint)."""
    T_cam_world = np.linalg.inv(T_world_cam)
    p = points_world @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
    uv, z = camera.project(p)
    front = z > 0.1
    uv, z = uv[front], z[front]
    u, v = np.rint(uv[:, 0]).astype(np.int64), np.rint(uv[:, 1]).astype(np.int64)
    inside = (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
    u, v, z = u[inside], v[inside], z[inside]
    flat = v * camera.width + u
    out = np.full(camera.width * camera.height, np.inf)
    np.minimum.at(out, flat, z)
    out[np.isinf(out)] = np.nan
    out = out.reshape(camera.height, camera.width)
    if dense_depth is not None:
        with np.errstate(invalid="ignore"):
            out[~(out <= dense_depth * (1 + tolerance) + 0.1)] = np.nan
    return out.astype(np.float32)
