"""``mono3d bench occupancy``: semantic occupancy checkpoints on held-out simulated drives.

Every checkpoint (one per method row: S4C baseline, MT-Occ variants; train them with the same budget,
see ``mono3d_ros/weights/occ_README.md``) is evaluated as SSCBench does (FOV mask, invalid voxels) at
12.8 / 25.6 / 51.2 m with the density threshold stored in the checkpoint, plus the rendered front-view
2-D mIoU next to the pseudo labels' own mIoU, the median time per full grid on this CPU (as the
predictor runs it: coarse-to-fine) and its agreement with the direct query.  Scene parameters of the
held-out drives are all options (``--condition``, ``--traffic-density``, ...); ``--png-dir`` writes an
input / bird's-eye / side-view picture per method.
"""
from __future__ import annotations

import argparse
import time
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import torch

from mono3d_ros.bench.report import add_json_argument, emit, format_table
from mono3d_ros.camera import PinholeCamera
from mono3d_ros.errors import UserError
from mono3d_ros.labels import SSC_CLASSES, SSC_ID, colorize

SKIP_FIELDS = {"name", "seed"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("checkpoints", type=Path, nargs="+", help="occupancy checkpoints (one per method)")
    parser.add_argument("--segmenter", type=Path, default=None,
                        help="segmenter whose pseudo labels are scored and that non-fusing rows are given "
                             "(default: the first checkpoint that contains one)")
    parser.add_argument("--preset", default="source", help="simulator preset of the held-out drives")
    parser.add_argument("--seeds", type=int, nargs="+", default=[950, 951], help="held-out drive seeds")
    parser.add_argument("--frames", type=int, default=9, help="frames per drive (every 2nd gets voxels)")
    parser.add_argument("--speed-runs", type=int, default=5, help="timed full-grid predictions per method")
    parser.add_argument("--png-dir", type=Path, default=None, help="write one picture per method here")
    parser.add_argument("--cache", type=Path, default=None, help="folder caching the rendered drives")
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    from mono3d_ros.sim.presets import DrivePreset

    scene = parser.add_argument_group("scene parameters (override the preset)")
    for f in fields(DrivePreset):
        if f.name in SKIP_FIELDS:
            continue
        kind = {"bool": _bool, "int": int, "float": float, "str": str}.get(str(f.type).split(" ")[0], float)
        scene.add_argument("--" + f.name.replace("_", "-"), dest=f"scene_{f.name}", type=kind, default=None)
    add_json_argument(parser)


def _bool(text: str) -> bool:
    if text.lower() in ("1", "true", "yes", "on"):
        return True
    if text.lower() in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true/false, got {text!r}")


def bev(labels: np.ndarray) -> np.ndarray:
    """Bird's-eye RGB (X rows far-to-near, Y columns left-to-right) of the top-most occupied voxel."""
    occ = labels > 0
    top = labels.shape[2] - 1 - np.argmax(occ[:, :, ::-1], axis=2)
    img = np.take_along_axis(labels, top[..., None], axis=2)[..., 0]
    img = np.where(occ.any(axis=2), img, 0)
    return colorize(img[::-1, ::-1])


def side(labels: np.ndarray) -> np.ndarray:
    """Side view RGB (Z rows top-down, X columns near-to-far) of the right-most occupied voxel."""
    occ = labels > 0
    first = np.argmax(occ, axis=1)
    img = np.take_along_axis(labels, first[:, None, :], axis=1)[:, 0, :]
    img = np.where(occ.any(axis=1), img, 0)
    return colorize(img.T[::-1])


def _picture(path: Path, title: str, rgb: np.ndarray, pred: np.ndarray, gt: np.ndarray) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 3, figsize=(13, 7), gridspec_kw={"height_ratios": [3, 1]})
    ax[0, 0].imshow(rgb), ax[0, 0].set_title("input")
    ax[0, 1].imshow(bev(pred)), ax[0, 1].set_title(f"{title}: bird's-eye")
    ax[0, 2].imshow(bev(gt)), ax[0, 2].set_title("ground truth: bird's-eye")
    ax[1, 1].imshow(side(pred), aspect="auto"), ax[1, 1].set_title("side view (x right, z up)")
    ax[1, 2].imshow(side(gt), aspect="auto"), ax[1, 2].set_title("ground truth: side view")
    ax[1, 0].axis("off")
    for a in ax.ravel():
        a.set_xticks([]), a.set_yticks([])
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from mono3d_ros.occupancy.checkpoint import build_model, read_checkpoint
    from mono3d_ros.occupancy.data import cached_samples
    from mono3d_ros.occupancy.evaluate import VoxelMetrics
    from mono3d_ros.occupancy.grid import GridQuery, GridSpec
    from mono3d_ros.occupancy.predictor import OccupancyPredictor
    from mono3d_ros.occupancy.pseudo import prepare
    from mono3d_ros.occupancy.segmenter import load_segmenter
    from mono3d_ros.occupancy.validation import validate
    from mono3d_ros.sim.presets import make_preset

    torch.set_num_threads(args.threads)
    overrides = {k[len("scene_"):]: v for k, v in vars(args).items() if k.startswith("scene_") and v is not None}
    samples = [s for seed in args.seeds
               for s in cached_samples(make_preset(args.preset, seed=seed, **overrides), args.frames, 2, 1, args.cache)]
    if not samples:
        raise UserError("no held-out samples: use --frames 3 or more")
    spec = GridSpec()
    external = load_segmenter(args.segmenter) if args.segmenter else None
    if external is None:  # score every row's pseudo labels with the same segmenter: the first one shipped
        external = next((seg for seg in (build_model(read_checkpoint(p))[1] for p in args.checkpoints)
                         if seg is not None), None)
    rows, class_rows, flat = [], [], {}
    for path in args.checkpoints:
        ckpt = read_checkpoint(path)
        model, segmenter = build_model(ckpt)
        scorer = external or segmenter
        if scorer is None:
            raise UserError(f"{path} has no segmenter: pass --segmenter to score pseudo labels and fuse")
        name = path.stem
        cfg = replace(model.cfg, label_refinement=False)  # test time: no refinement, no teacher depth
        prepared = [prepare(s, cfg, segmenter or scorer, None) for s in samples]
        if args.segmenter is not None and segmenter is not None:  # score the given segmenter's labels
            for p in prepared:
                p.pseudo = torch.cat([external.predict(p.images[i:i + 8]) for i in range(0, len(p.images), 8)])
        metrics = validate(model, prepared, spec, (ckpt["threshold"],))
        predictor = OccupancyPredictor(model, segmenter, tuple(ckpt["input_size"]), ckpt["threshold"], spec)
        first = samples[0]
        camera = PinholeCamera(first.K[0], first.rgb.shape[2], first.rgb.shape[1])
        times = []
        for _ in range(max(1, args.speed_runs)):
            t0 = time.perf_counter()
            result = predictor.predict(first.rgb[0], camera)
            times.append(1000.0 * (time.perf_counter() - t0))
        state = model.encode(prepared[0].images[:1], prepared[0].K_norm0, prepared[0].onehot)
        direct = GridQuery(spec, camera, model.cfg.attention_window)(model, state, ckpt["threshold"]).labels
        either = (direct > 0) | (result.labels > 0)
        agreement = float((direct == result.labels).mean())
        row = {"method": name, "threshold": ckpt["threshold"]}
        for r, v in metrics["voxel"].items():
            row[f"iou_{r:g}m"] = v["iou"]
            row[f"miou_{r:g}m"] = v["miou"]
        row["render2d_miou"] = metrics["rendered_2d_miou"]
        row["pseudo2d_miou"] = metrics["pseudo_2d_miou"]
        row["ms_per_grid"] = float(np.median(times))
        row["c2f_agree"] = agreement
        rows.append(row)
        class_rows.append({"method": name, **{c: metrics["voxel"][51.2]["class_iou"][c] for c in SSC_CLASSES[1:]}})
        for k, v in row.items():
            if k != "method":
                flat[f"{name}.{k}"] = v
        for c, v in class_rows[-1].items():
            if c != "method":
                flat[f"{name}.class_iou_51.2m.{c}"] = v
        flat[f"{name}.occupied_voxels_disagreeing_c2f"] = int((direct != result.labels)[either].sum())
        if args.png_dir is not None and first.voxels is not None:
            _picture(args.png_dir / f"occupancy_{name}.png", name, first.rgb[0], result.labels, first.voxels)
    trivial = VoxelMetrics(spec.voxel_size)  # reference: every FOV voxel occupied by the most common class
    for smp in samples:
        if smp.voxels is not None:
            trivial.update(np.where(smp.fov, np.uint8(SSC_ID["building"]), np.uint8(0)), smp.voxels, smp.fov)
    ref = trivial.compute()
    rows.append({"method": "all-building", **{k: v for r, m in ref.items()
                                               for k, v in ((f"iou_{r:g}m", m["iou"]), (f"miou_{r:g}m", m["miou"]))}})
    for r, m in ref.items():
        flat[f"all-building.iou_{r:g}m"], flat[f"all-building.miou_{r:g}m"] = m["iou"], m["miou"]
    flat.update({"samples": len(samples), "seeds": " ".join(map(str, args.seeds)), "threads": args.threads})
    print(format_table(rows, title=f"occupancy on held-out drives (preset {args.preset}, seeds {args.seeds})"))
    emit(class_rows, flat, args.json, title="per-class IoU at 51.2 m")
    return 0
