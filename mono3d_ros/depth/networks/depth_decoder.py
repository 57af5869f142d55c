"""Monodepth2-layout multi-scale depth decoder.

Parameter names follow Monodepth2's ``depth.pth``: one ``ModuleList`` called ``decoder`` holding, in this
order, ``upconv(4,0), upconv(4,1), upconv(3,0), ..., upconv(0,1)`` (``ConvBlock``: ``decoder.<i>.conv.conv.*``)
then ``dispconv(s)`` for each scale (``Conv3x3``: ``decoder.<10+s>.conv.*``).  Output: a sigmoid map per
scale; what the map means (disparity or depth / max_depth) is the job of :mod:`mono3d_ros.depth.model`.
"""
from __future__ import annotations

from typing import Sequence

import torch
import torch.nn.functional as F
from torch import nn

MONODEPTH2_DECODER_CHANNELS = (16, 32, 64, 128, 256)


class Conv3x3(nn.Module):
    """Reflection-padded 3x3 convolution (names ``pad``, ``conv``)."""

    def __init__(self, in_ch: int, out_ch: int) -> None:
        super().__init__()
        self.pad = nn.ReflectionPad2d(1)
        self.conv = nn.Conv2d(in_ch, out_ch, 3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(self.pad(x))


class ConvBlock(nn.Module):
    """Conv3x3 followed by ELU (names ``conv``, ``nonlin``)."""

    def __init__(self, in_ch: int, out_ch: int) -> None:
        super().__init__()
        self.conv = Conv3x3(in_ch, out_ch)
        self.nonlin = nn.ELU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.nonlin(self.conv(x))


class DepthDecoder(nn.Module):
    """U-Net style decoder: nearest x2 upsampling, skip connections, a sigmoid head at each of ``scales``.

    ``forward(features)`` returns ``{scale: (B, 1, H / 2**scale, W / 2**scale)}`` in (0, 1).
    """

    def __init__(self, num_ch_enc: Sequence[int], scales: Sequence[int] = (0, 1, 2, 3),
                 num_ch_dec: Sequence[int] = MONODEPTH2_DECODER_CHANNELS, num_output_channels: int = 1) -> None:
        super().__init__()
        self.scales = tuple(scales)
        self.num_ch_dec = list(num_ch_dec)
        blocks: list[nn.Module] = []
        for i in range(4, -1, -1):
            in_ch = num_ch_enc[-1] if i == 4 else self.num_ch_dec[i + 1]
            blocks.append(ConvBlock(in_ch, self.num_ch_dec[i]))
            skip = num_ch_enc[i - 1] if i > 0 else 0
            blocks.append(ConvBlock(self.num_ch_dec[i] + skip, self.num_ch_dec[i]))
        blocks += [Conv3x3(self.num_ch_dec[s], num_output_channels) for s in self.scales]
        self.decoder = nn.ModuleList(blocks)

    def forward(self, features: Sequence[torch.Tensor]) -> dict[int, torch.Tensor]:
        outputs: dict[int, torch.Tensor] = {}
        x = features[-1]
        for k, i in enumerate(range(4, -1, -1)):
            x = F.interpolate(self.decoder[2 * k](x), scale_factor=2.0, mode="nearest")
            if i > 0:
                x = torch.cat([x, features[i - 1]], 1)
            x = self.decoder[2 * k + 1](x)
            if i in self.scales:
                outputs[i] = torch.sigmoid(self.decoder[10 + self.scales.index(i)](x))
        return outputs
