"""Validation of a trained field on held-out samples: SSCBench voxel metrics and rendered 2-D semantics."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.occupancy.data import MultiViewSample
from mono3d_ros.occupancy.evaluate import SemanticMetrics2D, VoxelMetrics
from mono3d_ros.occupancy.grid import GridQuery, GridSpec
from mono3d_ros.occupancy.model import FieldState, OccupancyNet
from mono3d_ros.occupancy.pseudo import Prepared
from mono3d_ros.occupancy.rays import pixel_rays
from mono3d_ros.occupancy.render import render_field

THRESHOLDS = (0.01, 0.02, 0.05, 0.1, 0.25, 0.5, 1.0, 2.0)  # density cut-offs tried on validation (best IoU kept)


@torch.no_grad()
def render_view_semantics(model: OccupancyNet, state: FieldState, K: torch.Tensor, cam_to_ref: torch.Tensor,
                          height: int, width: int, num_samples: int = 64, rows: int = 8) -> torch.Tensor:
    """Argmax of the rendered class distribution for every pixel of a view (H, W)."""
    out = []
    for y0 in range(0, height, rows):
        ys, xs = torch.meshgrid(torch.arange(y0, min(y0 + rows, height)), torch.arange(width), indexing="ij")
        o, d, _ = pixel_rays(torch.stack([xs, ys], -1).reshape(-1, 2), K, cam_to_ref)
        out.append(render_field(model, state, o, d, num_samples).semantics.argmax(-1).reshape(ys.shape))
    return torch.cat(out)


def sample_grid(sample: MultiViewSample, base: GridSpec) -> GridSpec:
    """``base`` placed where the sample's voxel ground truth is (its origin follows the camera height)."""
    if sample.origin is None:
        return base
    return replace(base, origin=tuple(float(v) for v in sample.origin))


@torch.no_grad()
def validate(model: OccupancyNet, val: list[Prepared], spec: GridSpec, thresholds=THRESHOLDS) -> dict:
    """Voxel metrics (per range, at the best of ``thresholds`` by 51.2 m IoU) and 2-D rendered / pseudo-label mIoU.

    Pass a single threshold for a test set (choosing it there would tune on the test data).
    """
    model.eval()
    H, W = val[0].images.shape[-2:]
    camera = PinholeCamera(val[0].K[0].double().numpy(), W, H)
    queries: dict[tuple, GridQuery] = {}
    voxel = {t: VoxelMetrics(spec.voxel_size) for t in thresholds}
    rendered, pseudo = SemanticMetrics2D(), SemanticMetrics2D()
    for p in val:
        state = model.encode(p.images[:1], p.K_norm0, p.onehot)
        if p.sample.voxels is not None:
            grid = sample_grid(p.sample, spec)
            key = (grid.origin, grid.voxel_size, grid.shape)
            if key not in queries:
                queries[key] = GridQuery(grid, camera, model.cfg.attention_window)
            result = queries[key](model, state, min(thresholds))
            for t, m in voxel.items():
                m.update(result.labels_at(t), p.sample.voxels, p.sample.fov)
        sem = render_view_semantics(model, state, p.K[0], p.cam_to_ref[0], H, W)
        rendered.update(sem.numpy(), p.sample.semantic[0])
        pseudo.update(p.pseudo[0].numpy(), p.sample.semantic[0])
    per_t = {t: m.compute() for t, m in voxel.items()}
    best = max(thresholds, key=lambda t: np.nan_to_num(per_t[t][51.2]["iou"], nan=-1.0))
    model.train()
    return {"threshold": best, "voxel": per_t[best], "rendered_2d_miou": rendered.compute()["miou"],
            "pseudo_2d_miou": pseudo.compute()["miou"]}


def format_metrics(metrics: dict) -> str:
    vox = "  ".join(f"{r:g} m: IoU {v['iou']:.4f} mIoU {v['miou']:.4f}" for r, v in metrics["voxel"].items())
    return (f"{vox}  (density >= {metrics['threshold']:g}); rendered 2-D mIoU {metrics['rendered_2d_miou']:.4f}, "
            f"pseudo labels {metrics['pseudo_2d_miou']:.4f}")


__all__ = ["render_view_semantics", "sample_grid", "validate", "format_metrics", "THRESHOLDS"]
