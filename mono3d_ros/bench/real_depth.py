"""``mono3d bench real-depth``: the shipped depth model on a real DDAD-rig front camera against projected LiDAR.

Data: the TRI-ML/dgp test scene (``tri_dgp_test_scene/scene_01``: three consecutive 1936 x 1216 CAMERA_01
frames, ~1 s apart, with the 360-degree LiDAR).  Ground truth: the sample's LiDAR z-buffered into the camera
(:meth:`~mono3d_ros.datasets.dgp.DgpSample.sparse_depth`), evaluated within ``--max-depth`` (the model's 80 m).
Camera height for scale alignment: by default a RANSAC road plane fitted to the LiDAR of each frame
(:func:`~mono3d_ros.datasets.dgp.camera_height_from_lidar`), median over the frames.

Rows, all from the same supervised source checkpoint, one :class:`~mono3d_ros.depth.tta.DepthTTA` code path:

- ``source``: no scale alignment, no adaptation (the image at its own resolution, cropped to the stride);
- ``scale_alignment``: focal + height alignment, no adaptation;
- ``full_tta``: scale alignment + the full adaptation over the frames in sequence (the frames are ~1 s
  apart, so the pair gap is widened to ``--max-gap-s``; metrics are those of each frame's own output).

Metrics without median scaling are the headline; median-scaled ones are reported too (``*_med``).
"""
from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from mono3d_ros.bench.report import add_json_argument, emit
from mono3d_ros.datasets import real_data_dir
from mono3d_ros.datasets.dgp import DgpSample, camera_height_from_lidar, load_dgp_scene
from mono3d_ros.depth.checkpoint import load_checkpoint
from mono3d_ros.depth.metrics import METRIC_NAMES, MetricMean, evaluate_depth
from mono3d_ros.depth.tta import DepthTTA, TTAConfig
from mono3d_ros.errors import UserError

WEIGHTS = Path(__file__).resolve().parent.parent / "weights"
ROWS: dict[str, dict] = {
    "source": dict(adapt=False, focal_alignment=False, height_alignment=False),
    "scale_alignment": dict(adapt=False),
    "full_tta": dict(),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", type=Path, default=real_data_dir() / "tri_dgp_test_scene" / "scene_01",
                        help="DGP scene folder")
    parser.add_argument("--camera", default="CAMERA_01", help="camera datum name")
    parser.add_argument("--frames", type=int, default=0, help="use only the first N frames (0 = all)")
    parser.add_argument("--camera-height", type=float, default=None,
                        help="camera height above the road in m (default: RANSAC road plane from the LiDAR)")
    parser.add_argument("--sup", type=Path, default=WEIGHTS / "depth_sup_lite.pt", help="supervised checkpoint")
    parser.add_argument("--selfsup", type=Path, default=WEIGHTS / "depth_selfsup_lite.pt",
                        help="self-supervised checkpoint (with pose)")
    parser.add_argument("--rows", default=",".join(ROWS), help=f"comma-separated rows ({', '.join(ROWS)})")
    parser.add_argument("--lr", type=float, default=1e-5)
    parser.add_argument("--steps", type=int, default=1)
    parser.add_argument("--max-gap-s", type=float, default=1.5,
                        help="largest frame gap that still pairs frames (the scene's samples are ~1 s apart)")
    parser.add_argument("--max-depth", type=float, default=80.0, help="evaluation cap on LiDAR depth (m)")
    parser.add_argument("--threads", type=int, default=1)
    add_json_argument(parser)


def run_row(tta: DepthTTA, samples: list[DgpSample], gts: list[np.ndarray], max_depth: float
            ) -> tuple[MetricMean, MetricMean, float]:
    """Frames in sequence through ``tta``: mean metrics without / with median scaling, median ms per frame."""
    raw, med, times = MetricMean(), MetricMean(), []
    for sample, gt in zip(samples, gts):
        t0 = time.perf_counter()
        result = tta.process(sample.image, sample.camera, sample.stamp_us * 1000)
        times.append((time.perf_counter() - t0) * 1e3)
        raw.add(evaluate_depth(result.depth, gt, max_depth=max_depth))
        med.add(evaluate_depth(result.depth, gt, max_depth=max_depth, median_scaling=True))
    return raw, med, float(np.median(times))


def run(args: argparse.Namespace) -> int:
    torch.set_num_threads(max(1, args.threads))
    rows = [r.strip() for r in args.rows.split(",") if r.strip()]
    if unknown := set(rows) - set(ROWS):
        raise UserError(f"unknown row(s) {', '.join(sorted(unknown))} (choose from {', '.join(ROWS)})")
    samples = load_dgp_scene(args.scene, camera_name=args.camera)
    if args.frames > 0:
        samples = samples[:args.frames]
    gts = [s.sparse_depth() for s in samples]
    heights = [camera_height_from_lidar(s.lidar_cam) for s in samples]
    height = args.camera_height if args.camera_height is not None else float(np.median(heights))
    lidar_px = [int((g > 0).sum()) for g in gts]
    print(f"{args.scene.name}/{args.camera}: {len(samples)} frames {samples[0].camera.width}x"
          f"{samples[0].camera.height}, fx {samples[0].camera.fx:.1f} px, LiDAR px per frame {lidar_px}, "
          f"road-plane camera height {', '.join(f'{h:.3f}' for h in heights)} m -> using {height:.3f} m", flush=True)

    sup = load_checkpoint(args.sup)
    selfsup = load_checkpoint(args.selfsup) if "full_tta" in rows else None
    base = TTAConfig(camera_height_m=height, lr=args.lr, steps=args.steps, max_gap_s=args.max_gap_s)
    table, flat = [], {"frames": len(samples), "camera_height_m": height,
                       "lidar_px_per_frame_mean": float(np.mean(lidar_px))}
    for row in rows:
        config = replace(base, **ROWS[row])
        tta = DepthTTA(config, sup, selfsup if config.adapt else None)
        raw, med, ms = run_row(tta, samples, gts, args.max_depth)
        if not raw.count:
            raise UserError(f"row {row}: no frame had a predicted pixel with LiDAR ground truth")
        m, mm = raw.mean(), med.mean()
        W, H = tta._plan.input_size
        table.append({"row": row, "input": f"{W}x{H}", **{k: m[k] for k in METRIC_NAMES},
                      "abs_rel_med": mm["abs_rel"], "rmse_med": mm["rmse"], "a1_med": mm["a1"],
                      "median_scale": mm["median_scale"], "coverage": m["coverage"], "ms_frame": ms})
        for k in METRIC_NAMES:
            flat[f"{row}.{k}"] = m[k]
            flat[f"{row}.{k}_median_scaled"] = mm[k]
        flat |= {f"{row}.median_scale": mm["median_scale"], f"{row}.coverage": m["coverage"],
                 f"{row}.input": f"{W}x{H}", f"{row}.ms_per_frame_median": ms,
                 f"{row}.frames_adapted": tta.frames_adapted, f"{row}.rollbacks": tta.rollbacks}
    load = os.getloadavg()
    flat["load_avg_1min"] = load[0]
    emit(table, flat, args.json, title=f"real DDAD-rig depth vs LiDAR (<= {args.max_depth:g} m), "
                                       f"{len(samples)} frames, camera height {height:.3f} m, "
                                       f"load avg {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    return 0
