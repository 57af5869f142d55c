"""Monodepth2-layout pose decoder: squeeze 1x1 -> pose_0 3x3 -> pose_1 3x3 -> pose_2 1x1, spatial mean, x0.01.

Parameter names follow Monodepth2's ``pose.pth`` (a ``ModuleList`` ``net``: ``net.0`` = squeeze,
``net.1..3`` = pose_0..2).  Monodepth2 trains it with ``num_frames_to_predict_for=2`` (12 outputs) and
uses the first 6: axis-angle and translation of the first pair.
"""
from __future__ import annotations

from typing import Sequence

import torch
from torch import nn


class PoseDecoder(nn.Module):
    def __init__(self, num_ch_enc: Sequence[int], num_input_features: int = 1,
                 num_frames_to_predict_for: int = 2, channels: int = 256) -> None:
        super().__init__()
        self.num_frames_to_predict_for = num_frames_to_predict_for
        c = channels  # 256 in Monodepth2; narrower for the lite model
        self.net = nn.ModuleList([
            nn.Conv2d(num_ch_enc[-1], c, 1),                       # squeeze
            nn.Conv2d(num_input_features * c, c, 3, 1, 1),         # pose_0
            nn.Conv2d(c, c, 3, 1, 1),                              # pose_1
            nn.Conv2d(c, 6 * num_frames_to_predict_for, 1),        # pose_2
        ])
        self.relu = nn.ReLU()

    def forward(self, features: Sequence[Sequence[torch.Tensor]]) -> tuple[torch.Tensor, torch.Tensor]:
        """``features``: one encoder output list per input feature stack.  Returns axis-angle and translation,
        each ``(B, num_frames_to_predict_for, 1, 3)``."""
        x = torch.cat([self.relu(self.net[0](f[-1])) for f in features], 1)
        x = self.relu(self.net[1](x))
        x = self.relu(self.net[2](x))
        x = 0.01 * self.net[3](x).mean((2, 3)).view(-1, self.num_frames_to_predict_for, 1, 6)
        return x[..., :3], x[..., 3:]
