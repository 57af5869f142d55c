"""``mono3d sim drive``: render a drive of a domain preset and write it as a bag and/or dataset folders.

Examples::

    mono3d sim drive --preset source --frames 200 --format kitti --out out/kitti_source
    mono3d sim drive --preset ddad --condition night --size 320x200 --format bag --out out/ddad_night.bag
    mono3d sim drive --preset waymo --format sscbench --voxel-every 5 --out out/ssc_waymo

``--focal`` is in pixels of the output image; without it the preset's focal/width ratio is kept.
"""
from __future__ import annotations

import argparse
import re
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from mono3d_ros.errors import UserError
from mono3d_ros.sim.conditions import CONDITIONS
from mono3d_ros.sim.palettes import PALETTES
from mono3d_ros.sim.presets import PRESETS, make_preset
from mono3d_ros.sim.rig import CAMERA_NAMES

FORMATS = ("bag", "kitti", "sscbench")


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise UserError(f"--size must look like 320x96, got {text!r}") from None
    if w < 8 or h < 8:
        raise UserError(f"--size {text} is too small")
    return w, h


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="source", help=f"domain preset: {', '.join(PRESETS)}")
    parser.add_argument("--size", help="output WIDTHxHEIGHT (default: the preset's)")
    parser.add_argument("--focal", type=float, help="focal length in px of the output image")
    parser.add_argument("--height", type=float, dest="camera_height", help="camera height above the road, m")
    parser.add_argument("--pitch", type=float, dest="pitch_deg", help="camera pitch in degrees (down > 0)")
    parser.add_argument("--condition", help=f"{', '.join(CONDITIONS)}")
    parser.add_argument("--palette", help=f"texture palette: {', '.join(PALETTES)}")
    parser.add_argument("--traffic", type=float, dest="traffic_density", help="traffic/people density factor")
    parser.add_argument("--speed", type=float, help="ego speed in m/s")
    parser.add_argument("--no-shadows", action="store_const", const=False, dest="shadows")
    parser.add_argument("--baseline", type=float, dest="stereo_baseline", help="stereo baseline in m (0.54)")
    parser.add_argument("--side-yaw", type=float, dest="side_yaw_deg", help="side camera yaw in degrees (90)")
    parser.add_argument("--fps", type=float, help="frame rate in Hz (10)")
    parser.add_argument("--seed", type=int, help="world and noise seed")
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--cameras", default=",".join(CAMERA_NAMES),
                        help=f"comma list from {', '.join(CAMERA_NAMES)}")
    parser.add_argument("--no-lidar", action="store_true", help="skip the sparse LiDAR depth")
    parser.add_argument("--voxel-every", type=int, default=0,
                        help="voxel grid every N frames (default: none for kitti/bag, 5 for sscbench)")
    parser.add_argument("--format", default="kitti", help=f"comma list from {', '.join(FORMATS)}")
    parser.add_argument("--out", type=Path, required=True, help="output folder (bag: the bag directory)")
    parser.add_argument("--drive", type=int, default=None, help="drive number in folder names (default: seed)")
    parser.add_argument("--date", default="2000_01_01",
                        help="KITTI date folder (YYYY_MM_DD; one per camera calibration)")
    parser.add_argument("--drives", type=int, default=1,
                        help="number of drives (seeds seed, seed+1, ...; bags go to OUT/drive_NNNN)")


def _output(out: Path, fmt: str, formats: int, drives: int, drive: int) -> Path:
    """Where format ``fmt`` goes: OUT, or OUT/<fmt> with several formats; bags get one folder per drive."""
    path = out if formats == 1 else out / fmt
    return path / f"drive_{drive:04d}" if fmt == "bag" and drives > 1 else path


def run(args: argparse.Namespace) -> int:
    from mono3d_ros.sim.driving import DriveSimulator
    from mono3d_ros.sim.exporters import make_writer

    formats = [f.strip() for f in args.format.split(",") if f.strip()]
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise UserError(f"unknown --format {','.join(bad) or args.format!r} (choose from {', '.join(FORMATS)})")
    width, height = parse_size(args.size) if args.size else (None, None)
    preset = make_preset(args.preset, width=width, height=height, focal=args.focal,
                         camera_height=args.camera_height, pitch_deg=args.pitch_deg, condition=args.condition,
                         palette=args.palette, traffic_density=args.traffic_density, speed=args.speed,
                         shadows=args.shadows, seed=args.seed, stereo_baseline=args.stereo_baseline,
                         side_yaw_deg=args.side_yaw_deg, fps=args.fps)
    every = args.voxel_every or (5 if "sscbench" in formats else 0)
    voxel_frames = tuple(range(0, args.frames, every)) if every > 0 else ()
    cameras = tuple(c.strip() for c in args.cameras.split(",") if c.strip())
    if not re.fullmatch(r"\d{4}_\d{2}_\d{2}", args.date):
        raise UserError(f"--date must look like 2011_09_26, got {args.date!r}")
    if args.drives < 1:
        raise UserError("--drives must be at least 1")
    for n in range(args.drives):
        drive_preset = replace(preset, seed=preset.seed + n)
        drive = (drive_preset.seed if args.drive is None else args.drive + n)
        sim = DriveSimulator(drive_preset, args.frames, cameras, lidar=not args.no_lidar, voxel_frames=voxel_frames)
        writers = [make_writer(f, sim, _output(args.out, f, len(formats), args.drives, drive), drive, args.date)
                   for f in formats]
        try:
            for frame in tqdm(sim, total=len(sim), desc=f"sim drive {preset.name}/{preset.condition} #{drive}",
                              unit="frame"):
                for writer in writers:
                    writer.write(frame)
        finally:
            for writer in writers:
                writer.close()
    print(f"wrote {args.drives} x {args.frames} frames ({preset.width}x{preset.height}, f={preset.focal_px:.1f}px, "
          f"h={preset.camera_height}m, {preset.condition}) as {', '.join(formats)} to {args.out}")
    return 0
