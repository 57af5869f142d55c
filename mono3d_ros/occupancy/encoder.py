"""Encoder-decoder producing the pixel-aligned feature map F (C x H x W) of the density-semantic field.

The network is the depth developer's depth model (:class:`mono3d_ros.depth.networks.ResnetEncoder` and
:class:`~mono3d_ros.depth.networks.DepthDecoder`, Monodepth2 names) with its last depth conv removed
(MT-Occ 7.3.2): the decoder's full-resolution features go through an output conv3x3 to ``d_out`` channels
(no activation, as BTS).  The submodules are called ``encoder`` and ``depth`` like ``DepthNet``, so a depth
checkpoint's state dict loads into them by name (:func:`load_depth_weights`).
Optional fusion: ``conv(concat(F_d, onehot))`` with the frozen segmenter's one-hot map.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import torch
import torch.nn as nn
import torch.nn.functional as F

from mono3d_ros.depth.networks import DepthDecoder, ResnetEncoder
from mono3d_ros.errors import UserError


class FeatureNet(nn.Module):
    """Image (B, 3, H, W) [+ one-hot semantics (B, C_sem, H, W)] -> pixel-aligned features (B, d_out, H, W)."""

    def __init__(self, d_out: int, num_layers: int, base_width: int, decoder_channels: Sequence[int],
                 fuse_classes: int = 0) -> None:
        super().__init__()
        self.encoder = ResnetEncoder(num_layers, base_width)
        self.depth = DepthDecoder(self.encoder.num_ch_enc, scales=(0,), num_ch_dec=decoder_channels)
        self.out = nn.Conv2d(decoder_channels[0], d_out, 3, padding=1, padding_mode="reflect")
        self.fusion = (nn.Conv2d(d_out + fuse_classes, d_out, 3, padding=1, padding_mode="reflect")
                       if fuse_classes else None)

    def decoder_features(self, image: torch.Tensor) -> torch.Tensor:
        """The depth decoder's last features before its depth conv (B, decoder_channels[0], H, W)."""
        feats = self.encoder(image)
        blocks = self.depth.decoder
        x = feats[-1]
        for k, i in enumerate(range(4, -1, -1)):
            x = F.interpolate(blocks[2 * k](x), scale_factor=2.0, mode="nearest")
            if i > 0:
                x = torch.cat([x, feats[i - 1]], 1)
            x = blocks[2 * k + 1](x)
        return x

    def forward(self, image: torch.Tensor, onehot: torch.Tensor | None = None) -> torch.Tensor:
        feats = self.out(self.decoder_features(image))
        if feats.shape[-2:] != image.shape[-2:]:  # sizes not divisible by 32
            feats = F.interpolate(feats, size=image.shape[-2:], mode="bilinear", align_corners=False)
        if self.fusion is None:
            return feats
        if onehot is None:
            raise ValueError("this model fuses 2-D semantics: pass the segmenter's one-hot map")
        return self.fusion(torch.cat([feats, onehot.to(feats.dtype)], dim=1))


def load_depth_weights(net: FeatureNet, path: Path) -> int:
    """Initialise encoder and decoder from a depth checkpoint (:mod:`mono3d_ros.depth.checkpoint` format).

    The depth conv(s) are dropped; every other tensor must match (same architecture preset, e.g. ``lite``).
    Returns the number of tensors loaded.
    """
    from mono3d_ros.depth.checkpoint import load_checkpoint

    state = load_checkpoint(path).state
    mine = net.state_dict()
    wanted = {f"{part}.{k}": v for part in ("encoder", "depth") for k, v in state.get(part, {}).items()}
    wanted = {k: v for k, v in wanted.items() if k in mine}
    mismatched = [k for k, v in wanted.items() if v.shape != mine[k].shape]
    expected = [k for k in mine if k.startswith(("encoder.", "depth.")) and "num_batches" not in k]
    if mismatched or len(wanted) < len(expected):
        raise UserError(f"depth checkpoint {path} does not match the occupancy encoder ({len(wanted)} of "
                        f"{len(expected)} tensors, {len(mismatched)} with other shapes): train it with the "
                        "same architecture preset (lite)")
    net.load_state_dict(wanted, strict=False)
    return len(wanted)


__all__ = ["FeatureNet", "load_depth_weights"]
