"""Losses for source training and test-time adaptation; general over shapes so other areas can reuse them.

* :func:`photometric_error` — per-pixel ``alpha * SSIM + (1 - alpha) * L1`` (alpha 0.85, Monodepth2);
* :func:`min_reprojection` — per-pixel minimum over source views with auto-masking of static pixels;
* :func:`edge_aware_smoothness` — gradients of (mean-normalised) disparity, down-weighted at image edges;
* :func:`silog_loss` — scale-invariant log loss ``alpha * sqrt(mean(d^2) - lambda * mean(d)^2)`` on a mask.
"""
from __future__ import annotations

from typing import Sequence

import torch

from mono3d_ros.depth.layers import SSIM

_SSIM = SSIM()


def photometric_error(pred: torch.Tensor, target: torch.Tensor, alpha: float = 0.85,
                      ssim: SSIM | None = None) -> torch.Tensor:
    """(B, C, H, W) images -> (B, 1, H, W) per-pixel error, channel-averaged."""
    l1 = (pred - target).abs().mean(1, keepdim=True)
    if alpha == 0:
        return l1
    s = (ssim or _SSIM)(pred, target).mean(1, keepdim=True)
    return alpha * s + (1 - alpha) * l1


def min_reprojection(reprojection: Sequence[torch.Tensor], identity: Sequence[torch.Tensor] = (),
                     noise: float = 1e-5, generator: torch.Generator | None = None
                     ) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-pixel minimum of (B, 1, H, W) errors over sources.  ``identity`` are the errors of the *unwarped*
    sources (auto-masking): where one of them wins, the pixel looks static and drops out.

    Returns ``(loss_map, automask)``: the per-pixel minimum (B, 1, H, W) and a bool map, True where a warped
    source won.  The tiny random noise on the identity errors breaks ties as Monodepth2 does.
    """
    reproj = torch.cat(list(reprojection), 1)
    if not identity:
        return reproj.min(1, keepdim=True)[0], torch.ones_like(reproj[:, :1], dtype=torch.bool)
    ident = torch.cat(list(identity), 1)
    if noise:
        ident = ident + noise * torch.randn(ident.shape, generator=generator, dtype=ident.dtype).to(ident.device)
    value, index = torch.cat([ident, reproj], 1).min(1, keepdim=True)
    return value, index >= ident.shape[1]


def edge_aware_smoothness(disp: torch.Tensor, image: torch.Tensor, normalise: bool = True) -> torch.Tensor:
    """Scalar smoothness of disparity (B, C, H, W) guided by ``image`` (B, C', H, W) at the same size.

    ``normalise`` divides the disparity by its per-image mean first (Monodepth2), so the loss does not push
    the scale-ambiguous disparity towards zero.
    """
    if normalise:
        disp = disp / (disp.mean((2, 3), keepdim=True) + 1e-7)
    dx = (disp[..., :, :-1] - disp[..., :, 1:]).abs()
    dy = (disp[..., :-1, :] - disp[..., 1:, :]).abs()
    ix = (image[..., :, :-1] - image[..., :, 1:]).abs().mean(-3, keepdim=True)
    iy = (image[..., :-1, :] - image[..., 1:, :]).abs().mean(-3, keepdim=True)
    return (dx * torch.exp(-ix)).mean() + (dy * torch.exp(-iy)).mean()


def silog_loss(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None = None,
               alpha: float = 10.0, lam: float = 0.85, eps: float = 1e-6) -> torch.Tensor:
    """Scale-invariant log loss over pixels where ``mask`` (any shape broadcastable to ``pred``) is True.

    With no valid pixel the loss is a zero that still depends on ``pred`` (so ``backward`` works).
    """
    valid = torch.ones_like(pred, dtype=torch.bool) if mask is None else mask.expand_as(pred).bool()
    valid = valid & (target > 0) & torch.isfinite(target)
    if not valid.any():
        return pred.sum() * 0.0
    d = torch.log(pred[valid].clamp_min(eps)) - torch.log(target[valid])
    return alpha * torch.sqrt((d.pow(2).mean() - lam * d.mean().pow(2)).clamp_min(1e-12))
