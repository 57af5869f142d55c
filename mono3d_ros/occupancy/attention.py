"""Spatial cross-task linear attention (MT-Occ 7.3.3, eq. 7.8-7.9).

For each task, Q and V are projections of that task's point features and K a projection of the other
task's, over a window of neighbouring points (consecutive samples along a ray in training, consecutive
voxels along the viewing axis in grid inference).  Linear ("efficient") attention: keys are normalised
over the window's points, queries over channels, so the cost is linear in the window length:

    G = softmax_points(K / sqrt(D))^T V        (D x D)
    F_att = softmax_channels(Q / sqrt(D)) G    (W x D)

The attended features are added to the input (residual), so an untrained module starts near identity.
The 1 / sqrt(D) scale is folded into the q and k projections' weights (no scaling pass over the points).
"""
from __future__ import annotations

import math

import torch
import torch.nn as nn
import torch.nn.functional as F


def linear_attention(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, scale: float | None = None) -> torch.Tensor:
    """Linear attention over the point axis -2: q, k, v (..., W, D) -> (..., W, D).

    ``scale``: factor on q and k before their softmax, default ``1 / sqrt(D)`` (1 for pre-scaled inputs).
    """
    scale = 1.0 / math.sqrt(q.shape[-1]) if scale is None else scale
    if scale != 1.0:
        q, k = q * scale, k * scale
    q_soft = torch.softmax(q, dim=-1)
    k_soft = torch.softmax(k, dim=-2).transpose(-1, -2)
    if q.shape[-2] < q.shape[-1]:  # short windows: (Q K^T) V costs W^2 D instead of W D^2, same result
        return (q_soft @ k_soft) @ v
    return q_soft @ (k_soft @ v)


class CrossTaskAttention(nn.Module):
    """Density and semantic point features (..., W, D) each attend with the other task's keys."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.q = nn.ModuleDict({t: nn.Linear(dim, dim) for t in ("density", "semantic")})
        self.k = nn.ModuleDict({t: nn.Linear(dim, dim) for t in ("density", "semantic")})
        self.v = nn.ModuleDict({t: nn.Linear(dim, dim) for t in ("density", "semantic")})

    def _project(self, kind: str, task: str, x: torch.Tensor) -> torch.Tensor:
        """Projection ``kind`` (q, k or v) of ``task``; q and k with the 1 / sqrt(D) scale folded in."""
        layer = getattr(self, kind)[task]
        if kind == "v":
            return layer(x)
        s = 1.0 / math.sqrt(layer.weight.shape[0])
        return F.linear(x, layer.weight * s, layer.bias * s)

    def forward(self, f_density: torch.Tensor, f_semantic: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        att_d = linear_attention(self._project("q", "density", f_density), self._project("k", "semantic", f_semantic),
                                 self._project("v", "density", f_density), scale=1.0)
        att_s = linear_attention(self._project("q", "semantic", f_semantic), self._project("k", "density", f_density),
                                 self._project("v", "semantic", f_semantic), scale=1.0)
        return att_d.add_(f_density), att_s.add_(f_semantic)


__all__ = ["linear_attention", "CrossTaskAttention"]
