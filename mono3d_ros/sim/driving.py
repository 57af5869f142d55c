"""The driving simulator: a rig driving along a procedural street at 10 Hz, rendering every camera with GT.

Usage::

    sim = DriveSimulator(make_preset("source", frames=...), frames=50)
    for frame in sim:                      # DriveFrame, deterministic from preset.seed
        view = frame.cameras["camera"]     # CameraFrame: rgb, depth, semantic, lidar_depth, camera, T_world_cam

Poses are 4x4 ``T_world_cam`` (optical frame -> world; world: x/y ground plane, z up).  The ego vehicle
drives in the right lane at ``preset.speed``; the world is built once per drive.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Iterator

import numpy as np
from threadpoolctl import threadpool_limits

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.errors import UserError
from mono3d_ros.sim import conditions as cond
from mono3d_ros.sim.driving_world import EGO_LATERAL, DrivingWorld, build_driving_world
from mono3d_ros.sim.lidar import LidarModel, scan, sparse_depth
from mono3d_ros.sim.palettes import PALETTES
from mono3d_ros.sim.presets import DrivePreset
from mono3d_ros.sim.render import RayScene, camera_rays, render_view
from mono3d_ros.sim.rig import CAMERA_NAMES, RigCamera, lidar_pose, make_rig
from mono3d_ros.sim.voxels import VoxelGrid, grid_origin, voxelize

START_S = 30.0  # metres of world behind the first frame
LOOKAHEAD = 130.0  # metres of world beyond the last frame


@dataclass
class CameraFrame:
    name: str
    camera: PinholeCamera
    T_world_cam: np.ndarray
    rgb: np.ndarray
    depth: np.ndarray  # float32 z metres, NaN = no surface (sky)
    semantic: np.ndarray  # uint8 SSCBench unified ids, 0 = sky/empty
    lidar_depth: np.ndarray | None  # float32 sparse z metres, NaN = no return


@dataclass
class DriveFrame:
    index: int
    stamp_ns: int
    T_world_vehicle: np.ndarray
    cameras: dict[str, CameraFrame]
    voxels: VoxelGrid | None


class DriveSimulator:
    """Renders ``frames`` frames of a drive with the cameras ``camera_names``.

    ``lidar``: also make the sparse LiDAR depth of every camera; ``voxel_frames``: frame indices that get
    the SSCBench voxel grid of the front camera (needs ``camera`` in ``camera_names``)."""

    def __init__(self, preset: DrivePreset, frames: int, camera_names: tuple[str, ...] = CAMERA_NAMES,
                 lidar: bool = True, voxel_frames: tuple[int, ...] = (), start_ns: int = 1_700_000_000_000_000_000,
                 lidar_model: LidarModel = LidarModel()) -> None:
        if frames < 1:
            raise UserError("--frames must be at least 1")
        unknown = set(camera_names) - set(CAMERA_NAMES)
        if unknown:
            raise UserError(f"unknown camera(s) {', '.join(sorted(unknown))} (choose from {', '.join(CAMERA_NAMES)})")
        if preset.condition not in cond.CONDITIONS:
            raise UserError(f"unknown condition {preset.condition!r} (choose from {', '.join(cond.CONDITIONS)})")
        if preset.palette not in PALETTES:
            raise UserError(f"unknown palette {preset.palette!r} (choose from {', '.join(PALETTES)})")
        if voxel_frames and "camera" not in camera_names:
            raise UserError("voxel grids need the front camera")
        self.preset = preset
        self.frames = frames
        self.condition = cond.CONDITIONS[preset.condition]
        self.lighting = replace(self.condition.lighting, shadows=self.condition.lighting.shadows and preset.shadows)
        self.rig: list[RigCamera] = make_rig(preset, camera_names)
        self.lidar = lidar
        self.lidar_model = lidar_model
        self.voxel_frames = set(voxel_frames)
        self.start_ns = start_ns
        self.duration = frames / preset.fps
        palette = PALETTES[preset.palette]
        if self.condition.wet_road:
            palette = replace(palette, asphalt=tuple(np.asarray(palette.asphalt) * (1 - self.condition.wet_road)))
        world_rng = np.random.default_rng([preset.seed, 0])
        length = START_S + preset.speed * self.duration + LOOKAHEAD
        self.world: DrivingWorld = build_driving_world(length, world_rng, palette, preset.traffic_density,
                                                       START_S, preset.speed, self.duration)
        self.static_scene = RayScene(self.world.static)
        self._rays = {rc.name: camera_rays(rc.camera) for rc in self.rig}
        self._lidar_dirs = lidar_model.directions(self._camera_sectors()) if lidar else None

    def _camera_sectors(self, margin: float = np.radians(3.0)) -> list[tuple[float, float]]:
        """Azimuth sector (centre, half width) of every rig camera's view in the vehicle frame."""
        sectors = []
        for rc in self.rig:
            forward = rc.T_vehicle_cam[:3, 2]
            half = np.arctan(max(rc.camera.cx + 0.5, rc.camera.width - rc.camera.cx - 0.5) / rc.camera.fx)
            sectors.append((float(np.arctan2(forward[1], forward[0])), float(half + margin)))
        return sectors

    def __len__(self) -> int:
        return self.frames

    def __iter__(self) -> Iterator[DriveFrame]:
        for i in range(self.frames):
            yield self.frame(i)

    def vehicle_pose(self, index: int) -> np.ndarray:
        """T_world_vehicle at frame ``index``."""
        return self.world.road.frame(START_S + self.preset.speed * index / self.preset.fps, EGO_LATERAL)

    def frame(self, index: int) -> DriveFrame:
        """Render frame ``index`` (deterministic: depends only on the preset and the index)."""
        with threadpool_limits(1):  # BLAS threads only contend on small (N, 3) products (10x slower)
            return self._frame(index)

    def _frame(self, index: int) -> DriveFrame:
        t = index / self.preset.fps
        T_wv = self.vehicle_pose(index)
        s = START_S + self.preset.speed * t
        dynamic, dynamic_solids = self.world.dynamic_at(t, s)
        scene = self.static_scene.with_dynamic(dynamic)
        def rng(stream: int) -> np.random.Generator:  # independent noise per sensor: same seed, same output
            return np.random.default_rng([self.preset.seed, 1, index, stream])

        lights: tuple = ()
        if self.condition.headlights:
            lights += cond.headlights(T_wv)
        if self.condition.street_lights:
            lights += cond.street_lights(self.world.lamps, T_wv[:3, 3])
        points = None
        if self.lidar:
            points = scan(scene, T_wv @ lidar_pose(self.preset), self._lidar_dirs, self.lidar_model, rng(0))
        cameras = {}
        for rc in self.rig:
            T_wc = T_wv @ rc.T_vehicle_cam
            noise = rng(1 + CAMERA_NAMES.index(rc.name))
            view = render_view(scene, rc.camera, T_wc, self.lighting, noise, lights, self._rays[rc.name])
            rgb = cond.add_rain(view.rgb, self.condition.rain, noise)
            lidar_depth = None if points is None else sparse_depth(points, rc.camera, T_wc, view.depth)
            cameras[rc.name] = CameraFrame(rc.name, rc.camera, T_wc, rgb, view.depth, view.semantic, lidar_depth)
        voxels = None
        if index in self.voxel_frames:
            front = cameras["camera"]
            voxels = voxelize([self.world.static, dynamic], self.world.solids + dynamic_solids, front.T_world_cam,
                              front.camera, front.depth, grid_origin(self.preset.camera_height))
        stamp = self.start_ns + int(round(index * 1e9 / self.preset.fps))
        return DriveFrame(index, stamp, T_wv, cameras, voxels)
