"""Training losses on rendered 8x8 patches (S4C ``ReconstructionLoss`` + MT-Occ depth guidance).

Patches are tensors (P, C, p, p).  Photometric: ``0.85 SSIM + 0.15 L1`` per pixel (the depth package's
:func:`~mono3d_ros.depth.losses.photometric_error`, SSIM inside each patch), minimum over render views; a ray is not counted for a
view when more than 90 % of its weight lies on invalid samples (outside the encoded or the render view:
S4C's ``weight_guided`` policy), and not at all when no view is valid.  Smoothness and SILog are the
depth package's (:func:`~mono3d_ros.depth.losses.edge_aware_smoothness`, :func:`depth_guidance`).
"""
from __future__ import annotations

import torch

from mono3d_ros.depth.losses import edge_aware_smoothness, photometric_error, silog_loss
from mono3d_ros.labels import SSC_ID, SSC_INVALID, NUM_SSC_CLASSES

#: S4C's class weights (sidewalk 10, pole 10, traffic-light 5 -> other-object, traffic-sign 10, person 5)
S4C_CLASS_WEIGHTS = torch.ones(NUM_SSC_CLASSES)
for _name, _w in (("sidewalk", 10.0), ("pole", 10.0), ("other-object", 5.0), ("traffic-sign", 10.0), ("person", 5.0)):
    S4C_CLASS_WEIGHTS[SSC_ID[_name]] = _w


def photometric_loss(rendered: torch.Tensor, target: torch.Tensor, invalid: torch.Tensor) -> torch.Tensor:
    """Mean min-over-views photometric error.

    rendered (P, V, 3, p, p), target (P, 3, p, p), invalid (P, V, p, p) bool per ray and view.
    """
    P, V = rendered.shape[:2]
    tgt = target[:, None].expand_as(rendered).reshape(P * V, *target.shape[1:])
    err = photometric_error(rendered.reshape(P * V, *rendered.shape[2:]), tgt)
    err = err.reshape(P, V, *err.shape[2:]).masked_fill(invalid, float("inf"))
    best = err.min(dim=1).values
    valid = torch.isfinite(best)
    return best[valid].mean() if valid.any() else rendered.sum() * 0.0


def semantic_nll(probs: torch.Tensor, labels: torch.Tensor, class_weights: torch.Tensor | None = None) -> torch.Tensor:
    """Weighted NLL of rendered class distributions (N, C) against labels (N,) (255 = ignored)."""
    valid = labels != SSC_INVALID
    if not valid.any():
        return probs.sum() * 0.0
    logp = torch.log(probs[valid] + 1e-5)
    target = labels[valid].long()
    w = torch.ones(probs.shape[-1]) if class_weights is None else class_weights
    return torch.nn.functional.nll_loss(logp, target, weight=w.to(logp.dtype))


def depth_guidance(rendered_z: torch.Tensor, teacher_z: torch.Tensor) -> torch.Tensor:
    """SILog between rendered and teacher z-depth (eq. 7.15 with lambda = 1, as a standard deviation)."""
    return silog_loss(rendered_z, teacher_z, alpha=1.0, lam=1.0)


__all__ = ["photometric_loss", "semantic_nll", "depth_guidance", "edge_aware_smoothness", "S4C_CLASS_WEIGHTS"]
