"""``mono3d bench sim``: driving-simulator speed on this machine.

Measures frames/s of the front camera (RGB + GT depth + semantics, shadows on) at 320x96 and 640x192, the
full rig (4 cameras + 64-beam LiDAR projected into each) at 320x96, and seconds per SSCBench voxel grid.
The world is built once before timing (its build time is reported separately).  On a shared machine the
wall-clock rate depends on the load, so frames per CPU second of this process (all threads) and the load
average are reported too.
"""
from __future__ import annotations

import argparse
import os
import time

from mono3d_ros.bench.report import add_json_argument, emit


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=20, help="timed frames per configuration")
    parser.add_argument("--voxel-grids", type=int, default=3, help="timed voxel grids")
    parser.add_argument("--preset", default="source")
    parser.add_argument("--condition", default="day")
    add_json_argument(parser)


def _time_frames(sim, frames: int) -> tuple[float, float]:
    """(frames per wall-clock second, frames per CPU second of this process, all threads)."""
    sim.frame(0)  # warm-up: embree scene build, caches
    wall, cpu = time.perf_counter(), time.process_time()
    for i in range(1, frames + 1):
        sim.frame(i)
    return frames / (time.perf_counter() - wall), frames / (time.process_time() - cpu)


def _elapsed(sim, frames: int) -> tuple[float, float]:
    """(wall, CPU) seconds to render frames 0..frames-1."""
    wall, cpu = time.perf_counter(), time.process_time()
    for i in range(frames):
        sim.frame(i)
    return time.perf_counter() - wall, time.process_time() - cpu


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
        fps, fps_cpu = _time_frames(sim, n)
        key = f"{label.replace('+', '_')}_{w}x{h}"
        rows.append({"config": f"{label} {w}x{h}", "frames_per_s": fps, "frames_per_cpu_s": fps_cpu,
                     "world_build_s": build_s, "world_faces": sim.world.static.num_faces})
        flat[f"{key}_frames_per_s"] = fps
        flat[f"{key}_frames_per_cpu_s"] = fps_cpu
        flat[f"{key}_world_build_s"] = build_s
    preset = make_preset(args.preset, condition=args.condition)
    grids = max(1, args.voxel_grids)
    sim = DriveSimulator(preset, grids, ("camera",), lidar=False, voxel_frames=tuple(range(grids)))
    plain = DriveSimulator(preset, grids, ("camera",), lidar=False)
    with_voxels = _elapsed(sim, grids)
    without = _elapsed(plain, grids)
    per_grid, per_grid_cpu = ((a - b) / grids for a, b in zip(with_voxels, without))
    rows.append({"config": "voxel grid 256x256x32", "frames_per_s": 1.0 / per_grid,
                 "frames_per_cpu_s": 1.0 / per_grid_cpu, "world_build_s": "", "world_faces": ""})
    flat["voxel_grid_s"] = per_grid
    flat["voxel_grid_cpu_s"] = per_grid_cpu
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    flat["load_average_1min"] = load
    flat["cpu_count"] = os.cpu_count() or 0
    emit(rows, flat, args.json, title=f"sim bench ({args.preset}/{args.condition}, {n} frames per row; voxel row: "
                                      f"grids per second; load average {load:.1f} on {os.cpu_count()} CPUs)")
    print(f"seconds per voxel grid: {per_grid:.3f} wall, {per_grid_cpu:.3f} CPU")
    return 0
