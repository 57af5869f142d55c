"""``mono3d sim sample-bags``: regenerate the small sample bags in ``bags/`` (deterministic).

* ``drive_source``: source preset (KITTI-like, f = 720 px at 1242 wide -> 185.5 px at 320x96, h = 1.65 m),
  30 frames at 10 Hz, front camera, GT depth / semantics / LiDAR depth / pose, voxels on frame 0.
* ``drive_shifted``: DDAD-like preset (f = 2180 px at 1936 wide -> 288.3 px at 256x160, h = 1.63 m,
  other texture palette), 20 frames, same topics.
* ``indoor_sit``: written by sim-indoor's ``mono3d_ros.sim.indoor_bag.write_sample_bag(path)`` when that
  module exists.
"""
from __future__ import annotations

import argparse
import importlib
import shutil
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from mono3d_ros.errors import UserError


@dataclass(frozen=True)
class DriveBagSpec:
    preset: str
    width: int
    height: int
    frames: int
    voxel_frames: tuple[int, ...] = (0,)
    seed: int = 0


DRIVE_BAGS: dict[str, DriveBagSpec] = {
    "drive_source": DriveBagSpec("source", 320, 96, 30, seed=1),
    "drive_shifted": DriveBagSpec("ddad", 256, 160, 20, seed=2),
}
INDOOR_BAG = "indoor_sit"


def write_drive_bag(spec: DriveBagSpec, path: Path) -> None:
    from mono3d_ros.sim.driving import DriveSimulator
    from mono3d_ros.sim.export_bag import DriveBagWriter
    from mono3d_ros.sim.presets import make_preset

    preset = make_preset(spec.preset, width=spec.width, height=spec.height, seed=spec.seed)
    sim = DriveSimulator(preset, spec.frames, ("camera",), lidar=True, voxel_frames=spec.voxel_frames)
    writer = DriveBagWriter(sim, path)
    try:
        for frame in tqdm(sim, total=spec.frames, desc=path.name, unit="frame"):
            writer.write(frame)
    finally:
        writer.close()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out-dir", type=Path, default=Path("bags"), help="folder of the sample bags")
    parser.add_argument("--only", help=f"comma list from {', '.join([*DRIVE_BAGS, INDOOR_BAG])}")
    parser.add_argument("--force", action="store_true", help="replace existing sample bags")


def run(args: argparse.Namespace) -> int:
    names = [*DRIVE_BAGS, INDOOR_BAG] if not args.only else [n.strip() for n in args.only.split(",")]
    unknown = [n for n in names if n not in DRIVE_BAGS and n != INDOOR_BAG]
    if unknown:
        raise UserError(f"unknown sample bag(s) {', '.join(unknown)}")
    for name in names:
        path = args.out_dir / name
        if path.exists():
            if not args.force:
                raise UserError(f"{path} exists (use --force to replace it)")
            shutil.rmtree(path)
        if name in DRIVE_BAGS:
            write_drive_bag(DRIVE_BAGS[name], path)
        else:
            try:
                indoor = importlib.import_module("mono3d_ros.sim.indoor_bag")
            except ModuleNotFoundError:
                print(f"skipped {name}: mono3d_ros.sim.indoor_bag is not available yet")
                continue
            indoor.write_sample_bag(path)
        size = sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
        print(f"wrote {path} ({size / 1e6:.2f} MB)")
    return 0
