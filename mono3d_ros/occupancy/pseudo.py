"""Pseudo labels of a multi-view sample: the frozen segmenter's output, optionally made view-consistent.

:func:`prepare` turns a :class:`~mono3d_ros.occupancy.data.MultiViewSample` into tensors with pseudo
labels for every view (refined against the same camera's other frame when ``label_refinement``), the
fused one-hot map of view 0 and the teacher depth (needed by refinement and depth guidance).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch

from mono3d_ros.occupancy.config import OccupancyConfig
from mono3d_ros.occupancy.data import MultiViewSample
from mono3d_ros.occupancy.rays import view_overlap
from mono3d_ros.occupancy.refine import refine_labels, warp_labels
from mono3d_ros.occupancy.sampling import normalise_intrinsics
from mono3d_ros.occupancy.segmenter import Segmenter, one_hot

#: teacher depth: (images (V, 3, H, W), sample) -> z-depth (V, H, W), NaN where unknown
DepthTeacher = Callable[[torch.Tensor, MultiViewSample], torch.Tensor]


@dataclass
class Prepared:
    """A sample with its pseudo labels (refined or not), fused one-hot and teacher depth, as tensors."""

    images: torch.Tensor          # (V, 3, H, W)
    K: torch.Tensor               # (V, 3, 3)
    cam_to_ref: torch.Tensor      # (V, 4, 4)
    labels: torch.Tensor          # (V, H, W) long, loss targets (255 = ignored)
    pseudo: torch.Tensor          # (V, H, W) long, raw segmenter output
    onehot: torch.Tensor | None   # (1, C, H, W) of view 0, when fused
    teacher: torch.Tensor | None  # (V, H, W) z-depth, NaN = none
    sample: MultiViewSample
    views: torch.Tensor           # ids of the views that overlap the encoded frustum (loss / render split)

    @property
    def K_norm0(self) -> torch.Tensor:
        H, W = self.images.shape[-2:]
        return normalise_intrinsics(self.K[:1], W, H)


def prepare(sample: MultiViewSample, cfg: OccupancyConfig, segmenter: Segmenter,
            teacher: DepthTeacher | None, min_overlap: float = 0.05) -> Prepared:
    """Pseudo labels from the frozen segmenter, refined against the same camera's other frame if enabled."""
    images = sample.images()
    K = torch.from_numpy(sample.K).float()
    poses = torch.from_numpy(sample.cam_to_ref).float()
    pseudo = torch.cat([segmenter.predict(images[i:i + 8]) for i in range(0, len(images), 8)])
    depth = teacher(images, sample) if teacher is not None else None
    labels = pseudo
    if cfg.label_refinement:
        V, half = len(images), len(images) // 2
        refined = []
        for v in range(V):
            src = (v + half) % V  # same camera, other frame
            warped = warp_labels(pseudo[src], depth[v], K[v], K[src], torch.linalg.inv(poses[src]) @ poses[v])
            refined.append(refine_labels(pseudo[v], warped))
        labels = torch.stack(refined)
    onehot = one_hot(pseudo[:1], cfg.num_classes) if cfg.semantic_fusion else None
    overlap = view_overlap(K, poses, *images.shape[-2:])
    views = torch.nonzero(overlap >= min_overlap).reshape(-1)
    if len(views) < 2:
        views = torch.arange(len(images))
    return Prepared(images, K, poses, labels, pseudo, onehot, depth, sample, views)


__all__ = ["Prepared", "prepare", "DepthTeacher"]
