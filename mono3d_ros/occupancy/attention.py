"""Spatial cross-task linear attention (MT-Occ 7.3.3, eq. 7.8-7.9).

For each task, Q and V are projections of that task's point features and K a projection of the other
task's, over a window of neighbouring points (consecutive samples along a ray in training, consecutive
voxels along the viewing axis in grid inference).  Linear ("efficient") attention: keys are normalised
over the window's points, queries over channels, so the cost is linear in the window length:

    G = softmax_points(K / sqrt(D))^T V        (D x D)
    F_att = softmax_channels(Q / sqrt(D)) G    (W x D)

The attended features are added to the input (residual), so an untrained module starts near identity.
"""
from __future__ import annotations

import math

import torch
import torch.nn as nn


def linear_attention(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Linear attention over the point axis -2: q, k, v (..., W, D) -> (..., W, D)."""
    scale = 1.0 / math.sqrt(q.shape[-1])
    q_soft = torch.softmax(q * scale, dim=-1)
    k_soft = torch.softmax(k * scale, dim=-2).transpose(-1, -2)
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

    def forward(self, f_density: torch.Tensor, f_semantic: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        att_d = linear_attention(self.q["density"](f_density), self.k["semantic"](f_semantic),
                                 self.v["density"](f_density))
        att_s = linear_attention(self.q["semantic"](f_semantic), self.k["density"](f_density),
                                 self.v["semantic"](f_semantic))
        return f_density + att_d, f_semantic + att_s


__all__ = ["linear_attention", "CrossTaskAttention"]
