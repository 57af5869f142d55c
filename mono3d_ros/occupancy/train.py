"""``mono3d train occupancy``: the density-semantic field from multi-view images and 2-D pseudo labels only.

Per step one sample: the front image at t is encoded; its 8 views (front, stereo, side left/right at t
and t+1) are split at random into loss views (8x8 patches whose rays are rendered) and render views
(colour sources), as S4C's ``kitti360-mono`` alternation.  Views that do not overlap the encoded frustum
are left out of the split (the simulator's side cameras look 90 degrees sideways, unlike KITTI-360's
wide fisheyes, so none of their rays or colour samples is ever valid).  Loss = photometric (min over render views)
+ 0.001 edge-aware smoothness + 0.02 semantic NLL (S4C class weights) [+ SILog depth guidance].
The MT-Occ switches come from the method preset (:data:`mono3d_ros.occupancy.config.PRESETS`).

Teacher depth (label refinement, depth guidance): the supervised depth checkpoint (``--depth-checkpoint``)
or, declared as such, the simulator's true depth (``--oracle-depth``).  Validation after every epoch:
SSCBench voxel IoU / mIoU on held-out drives and the rendered front-view 2-D mIoU.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from mono3d_ros.errors import UserError
from mono3d_ros.labels import SSC_INVALID
from mono3d_ros.occupancy.checkpoint import export_checkpoint, read_checkpoint, save_checkpoint
from mono3d_ros.occupancy.config import PRESETS, OccupancyConfig
from mono3d_ros.occupancy.data import MultiViewSample, cached_samples, command_line
from mono3d_ros.occupancy.encoder import load_depth_weights
from mono3d_ros.occupancy.grid import GridSpec
from mono3d_ros.occupancy.losses import (S4C_CLASS_WEIGHTS, depth_guidance, edge_aware_smoothness,
                                         photometric_loss, semantic_nll)
from mono3d_ros.occupancy.model import OccupancyNet
from mono3d_ros.occupancy.pseudo import DepthTeacher, Prepared, prepare
from mono3d_ros.occupancy.rays import balanced_patch_corners, gather_patches, patch_pixels, pixel_rays, uniform_patch_corners
from mono3d_ros.occupancy.render import render_colour, render_field, sample_view_colours
from mono3d_ros.occupancy.segmenter import load_segmenter
from mono3d_ros.occupancy.validation import format_metrics, validate

PATCH = 8


def training_step(model: OccupancyNet, p: Prepared, num_patches: int, num_samples: int,
                  weights: dict[str, float], generator: torch.Generator) -> dict[str, torch.Tensor]:
    """Losses of one sample (scalars; ``total`` is what to minimise)."""
    cfg = model.cfg
    H, W = p.images.shape[-2:]
    views = p.views[torch.randperm(len(p.views), generator=generator)]
    loss_views, render_views = views[: len(views) // 2], views[len(views) // 2:]
    state = model.encode(p.images[:1], p.K_norm0, p.onehot)
    patch_view = loss_views[torch.randint(len(loss_views), (num_patches,), generator=generator)]
    origins, dirs, z_per_t, targets, labels, teacher = [], [], [], [], [], []
    for v in patch_view.unique():
        n = int((patch_view == v).sum())
        corners = (balanced_patch_corners(p.labels[v], n, PATCH, generator) if cfg.balanced_sampling
                   else uniform_patch_corners(H, W, n, PATCH, generator))
        pix = patch_pixels(corners, PATCH)                                     # (n, 64, 2)
        o, d, zpt = pixel_rays(pix.reshape(-1, 2), p.K[v], p.cam_to_ref[v])
        origins.append(o), dirs.append(d), z_per_t.append(zpt)
        targets.append(gather_patches(p.images[v], pix))                       # (n, 64, 3)
        labels.append(p.labels[v][pix[..., 1], pix[..., 0]].reshape(-1))
        if p.teacher is not None:
            teacher.append(p.teacher[v][pix[..., 1], pix[..., 0]].reshape(-1))
    rend = render_field(model, state, torch.cat(origins), torch.cat(dirs), num_samples, True, generator)
    ref_to_cam = torch.linalg.inv(p.cam_to_ref[render_views])
    colours, col_invalid = sample_view_colours(rend.points, p.images[render_views], p.K[render_views], ref_to_cam)
    rgb = render_colour(rend.weights, colours)                                 # (R, Vr, 3)
    invalid = rend.field.invalid[0][..., None] | col_invalid                   # (R, S, Vr)
    bad = (rend.weights[..., None] * invalid.float()).sum(dim=1) > 0.9          # (R, Vr)
    P, Vr = num_patches, len(render_views)
    target = torch.cat(targets).permute(0, 2, 1).reshape(P, 3, PATCH, PATCH)
    rendered = rgb.reshape(P, PATCH * PATCH, Vr, 3).permute(0, 2, 3, 1).reshape(P, Vr, 3, PATCH, PATCH)
    bad = bad.reshape(P, PATCH * PATCH, Vr).permute(0, 2, 1).reshape(P, Vr, PATCH, PATCH)
    depth = rend.depth
    losses = {"photo": photometric_loss(rendered, target, bad),
              "smooth": edge_aware_smoothness((1.0 / depth.clamp(min=1e-3)).reshape(P, 1, PATCH, PATCH), target),
              "semantic": semantic_nll(rend.semantics, torch.cat(labels), S4C_CLASS_WEIGHTS)}
    if cfg.depth_guidance:
        losses["depth"] = depth_guidance(depth * torch.cat(z_per_t), torch.cat(teacher))
    losses["total"] = sum(weights[k] * v for k, v in losses.items())
    return losses


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, required=True, help="checkpoint to write (after every epoch)")
    parser.add_argument("--method", choices=sorted(PRESETS), default="mtocc", help="baseline or MT-Occ variant")
    parser.add_argument("--segmenter", type=Path, required=True, help="frozen 2-D segmenter checkpoint")
    parser.add_argument("--depth-checkpoint", type=Path, default=None,
                        help="supervised depth checkpoint (lite): encoder init and teacher depth")
    parser.add_argument("--oracle-depth", action="store_true",
                        help="use the simulator's true depth as teacher depth (declared oracle)")
    parser.add_argument("--preset", default="source", help="simulator domain preset")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training drive seeds")
    parser.add_argument("--val-seeds", type=int, nargs="+", default=[900], help="validation drive seeds")
    parser.add_argument("--frames", type=int, default=40, help="frames per training drive")
    parser.add_argument("--val-frames", type=int, default=9, help="frames per validation drive")
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--steps-per-epoch", type=int, default=0, help="default: one pass over the samples")
    parser.add_argument("--patches", type=int, default=32, help="8x8 patches per step")
    parser.add_argument("--samples", type=int, default=64, help="samples per ray")
    parser.add_argument("--lr", type=float, default=1e-4, help="decoder learning rate (Adam)")
    parser.add_argument("--encoder-lr-factor", type=float, default=0.1,
                        help="encoder lr factor when depth-initialised (MT-Occ: 0.1)")
    parser.add_argument("--lambda-smooth", type=float, default=0.001)
    parser.add_argument("--lambda-semantic", type=float, default=0.02)
    parser.add_argument("--lambda-depth", type=float, default=0.01)
    parser.add_argument("--cache", type=Path, default=None, help="folder caching the rendered drives")
    parser.add_argument("--resume", action="store_true", help="continue from --out if it exists")
    parser.add_argument("--export", type=Path, default=None,
                        help="at the end also write a release copy here (no optimizer, float16 weights)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1: shared machine)")


def _teacher(args: argparse.Namespace, cfg: OccupancyConfig) -> DepthTeacher | None:
    if not (cfg.label_refinement or cfg.depth_guidance):
        return None
    if args.oracle_depth:
        return lambda images, sample: torch.from_numpy(sample.depth)
    if args.depth_checkpoint is None:
        raise UserError("label refinement / depth guidance need --depth-checkpoint (or --oracle-depth)")
    from mono3d_ros.depth.checkpoint import load_checkpoint

    net = load_checkpoint(args.depth_checkpoint).build_depth().eval()
    if net.arch.head != "metric":
        raise UserError("the teacher depth checkpoint must be metric (supervised), not disparity")

    @torch.no_grad()
    def predict(images: torch.Tensor, sample: MultiViewSample) -> torch.Tensor:
        return net.predict(images)[:, 0]

    return predict


def run(args: argparse.Namespace) -> int:
    from mono3d_ros.sim.presets import make_preset

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    cfg = PRESETS[args.method]
    ckpt = read_checkpoint(args.out) if args.resume and args.out.is_file() else None
    if ckpt is not None:  # continue the stored model (sizes from the file), same method only
        stored = OccupancyConfig.from_dict(ckpt["config"])
        if stored.switches() != cfg.switches():
            raise UserError(f"{args.out} was trained with another method; drop --resume or change --out")
        cfg = stored
    segmenter = load_segmenter(args.segmenter)
    model = OccupancyNet(cfg)
    if cfg.depth_init and ckpt is None:
        if args.depth_checkpoint is None:
            print("note: no --depth-checkpoint, the encoder starts from random weights (depth_init skipped)")
        else:
            print(f"encoder initialised from {args.depth_checkpoint} ({load_depth_weights(model.features, args.depth_checkpoint)} tensors)")
    factor = args.encoder_lr_factor if (cfg.depth_init and args.depth_checkpoint is not None) else 1.0
    opt = torch.optim.Adam(model.param_groups(args.lr, factor))
    start_epoch, step = 0, 0
    if ckpt is not None:
        model.load_state_dict(ckpt["state"])
        opt.load_state_dict(ckpt["optimizer"])
        start_epoch, step = ckpt["epoch"], ckpt["step"]
        print(f"resumed {args.out} at epoch {start_epoch}, step {step}")
    teacher = _teacher(args, cfg)
    train = [prepare(s, cfg, segmenter, teacher) for seed in args.seeds
             for s in cached_samples(make_preset(args.preset, seed=seed), args.frames, 1, 0, args.cache)]
    val = [prepare(s, cfg, segmenter, teacher) for seed in args.val_seeds
           for s in cached_samples(make_preset(args.preset, seed=seed), args.val_frames, 2, 1, args.cache)]
    kept = np.mean([(p.labels != SSC_INVALID).float().mean().item() for p in train])
    print(f"{len(train)} training samples, {len(val)} validation samples; {100 * kept:.1f} % of pseudo-label pixels kept")
    weights = {"photo": 1.0, "smooth": args.lambda_smooth, "semantic": args.lambda_semantic, "depth": args.lambda_depth}
    steps = args.steps_per_epoch or len(train)
    H, W = train[0].images.shape[-2:]
    gen = torch.Generator().manual_seed(args.seed + start_epoch)
    metrics: dict = {}
    model.train()
    for epoch in range(start_epoch, args.epochs):
        bar = tqdm(range(steps), desc=f"occupancy {args.method} epoch {epoch + 1}/{args.epochs}")
        for _ in bar:
            p = train[int(torch.randint(len(train), (1,), generator=gen))]
            losses = training_step(model, p, args.patches, args.samples, weights, gen)
            opt.zero_grad()
            losses["total"].backward()
            opt.step()
            step += 1
            bar.set_postfix({k: f"{v.item():.3f}" for k, v in losses.items()})
        metrics = validate(model, val, GridSpec())
        print(f"epoch {epoch + 1}: {format_metrics(metrics)}")
        save_checkpoint(args.out, model, segmenter if cfg.semantic_fusion else None, (W, H), metrics["threshold"],
                        optimizer=opt.state_dict(), epoch=epoch + 1, step=step, metrics=metrics,
                        camera_K=train[0].sample.K[0].tolist(),
                        training_command=command_line("mono3d train occupancy", args))
    print(f"wrote {args.out}")
    if args.export is not None:
        export_checkpoint(args.out, args.export)
        print(f"wrote {args.export}")
    return 0
