"""``mono3d train segmenter``: the small frozen 2-D segmenter on simulated source-domain drives.

Short training on purpose (few drives, few epochs): its pseudo labels should carry the errors of a real
off-the-shelf segmenter used out of its domain.  Validation mIoU on a held-out drive after every epoch.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from mono3d_ros.occupancy.data import cached_samples, command_line
from mono3d_ros.occupancy.evaluate import SemanticMetrics2D
from mono3d_ros.occupancy.segmenter import Segmenter, save_segmenter


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, required=True, help="checkpoint file to write")
    parser.add_argument("--preset", default="source", help="simulator domain preset (default source)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[100, 101], help="training drive seeds")
    parser.add_argument("--val-seed", type=int, default=199, help="held-out validation drive seed")
    parser.add_argument("--frames", type=int, default=20, help="frames per drive")
    parser.add_argument("--epochs", type=int, default=8)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--cache", type=Path, default=None, help="folder caching the rendered drives")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1: shared machine)")


def _views(samples) -> tuple[torch.Tensor, torch.Tensor]:
    images = torch.cat([s.images() for s in samples])
    labels = torch.from_numpy(np.concatenate([s.semantic for s in samples])).long()
    return images, labels


def evaluate_segmenter(model: Segmenter, images: torch.Tensor, labels: torch.Tensor) -> dict:
    """2-D mIoU of the segmenter's predictions."""
    metric = SemanticMetrics2D(model.num_classes)
    model.eval()
    for i in range(0, len(images), 16):
        metric.update(model.predict(images[i:i + 16]).numpy(), labels[i:i + 16].numpy())
    return metric.compute()


def run(args: argparse.Namespace) -> int:
    from mono3d_ros.sim.presets import make_preset

    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    train = [s for seed in args.seeds
             for s in cached_samples(make_preset(args.preset, seed=seed), args.frames, 2, 0, args.cache)]
    val = cached_samples(make_preset(args.preset, seed=args.val_seed), args.frames, 2, 0, args.cache)
    images, labels = _views(train)
    val_images, val_labels = _views(val)
    model = Segmenter()
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    metrics: dict = {}
    for epoch in range(args.epochs):
        model.train()
        order = torch.randperm(len(images))
        bar = tqdm(range(0, len(order), args.batch), desc=f"segmenter epoch {epoch + 1}/{args.epochs}")
        for i in bar:
            idx = order[i:i + args.batch]
            x, y = images[idx], labels[idx]
            if torch.rand(()) < 0.5:
                x, y = x.flip(-1), y.flip(-1)
            loss = F.cross_entropy(model(x), y, ignore_index=255)
            opt.zero_grad()
            loss.backward()
            opt.step()
            bar.set_postfix(loss=f"{loss.item():.3f}")
        metrics = evaluate_segmenter(model, val_images, val_labels)
        print(f"epoch {epoch + 1}: validation mIoU {metrics['miou']:.4f}")
        save_segmenter(model, args.out, command_line("mono3d train segmenter", args), metrics | {"epoch": epoch + 1})
    print(f"wrote {args.out}")
    return 0
