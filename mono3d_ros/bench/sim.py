"""``mono3d bench sim``: driving-simulator speed on this machine.

Measures frames/s of the front camera (RGB + GT depth + semantics, shadows on) at 320x96 and 640x192, the
full rig (4 cameras + 64-beam LiDAR projected into each) at 320x96, and seconds per SSCBench voxel grid.
The world is built once before timing (its build time is reported separately).
"""
from __future__ import annotations

import argparse
import time

from mono3d_ros.bench.report import add_json_argument, emit


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=20, help="timed frames per configuration")
    parser.add_argument("--voxel-grids", type=int, default=3, help="timed voxel grids")
    parser.add_argument("--preset", default="source")
    parser.add_argument("--condition", default="day")
    add_json_argument(parser)


def _time_frames(sim, frames: int) -> float:
    sim.frame(0)  # warm-up: embree scene build, caches
    start = time.perf_counter()
    for i in range(1, frames + 1):
        sim.frame(i)
    return frames / (time.perf_counter() - start)


def run(args: argparse.Namespace) -> int:
    from mono3d_ros.sim.driving import DriveSimulator
    from mono3d_ros.sim.presets import make_preset
    from mono3d_ros.sim.rig import CAMERA_NAMES

    rows, flat = [], {}
    n = args.frames
    configs = [("front", 320, 96, ("camera",), False), ("front", 640, 192, ("camera",), False),
               ("rig4+lidar", 320, 96, CAMERA_NAMES, True)]
    for label, w, h, cams, lidar in configs:
        preset = make_preset(args.preset, width=w, height=h, condition=args.condition)
        start = time.perf_counter()
        sim = DriveSimulator(preset, n + 1, cams, lidar=lidar)
        build_s = time.perf_counter() - start
        fps = _time_frames(sim, n)
        key = f"{label.replace('+', '_')}_{w}x{h}"
        rows.append({"config": f"{label} {w}x{h}", "frames_per_s": fps, "world_build_s": build_s,
                     "world_faces": sim.world.static.num_faces})
        flat[f"{key}_frames_per_s"] = fps
        flat[f"{key}_world_build_s"] = build_s
    preset = make_preset(args.preset, condition=args.condition)
    grids = max(1, args.voxel_grids)
    sim = DriveSimulator(preset, grids, ("camera",), lidar=False, voxel_frames=tuple(range(grids)))
    plain = DriveSimulator(preset, grids, ("camera",), lidar=False)
    start = time.perf_counter()
    for i in range(grids):
        sim.frame(i)
    with_voxels = time.perf_counter() - start
    start = time.perf_counter()
    for i in range(grids):
        plain.frame(i)
    per_grid = (with_voxels - (time.perf_counter() - start)) / grids
    rows.append({"config": "voxel grid 256x256x32", "frames_per_s": 1.0 / per_grid, "world_build_s": "",
                 "world_faces": ""})
    flat["voxel_grid_s"] = per_grid
    emit(rows, flat, args.json, title=f"sim bench ({args.preset}/{args.condition}, {n} frames per row; "
                                      f"voxel row: grids/s = 1 / seconds per grid)")
    print(f"seconds per voxel grid: {per_grid:.3f}")
    return 0
