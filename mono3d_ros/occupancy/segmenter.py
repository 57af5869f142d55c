"""The frozen 2-D segmenter: a small encoder-decoder trained on simulated source-domain images.

It stands in for the thesis' Panoptic-DeepLab: its predictions are both the fused one-hot input
(MT-Occ 7.3.2) and the pseudo labels of the rendering loss, so they carry a real segmenter's errors.
Architecture: the occupancy feature network (ResNet-18 at width 16 with a Monodepth2 decoder, fixed by
:data:`ARCH`) with ``num_classes`` output channels as logits.  Checkpoint: ``{"format": "mono3d_ros.segmenter", "num_classes", "state",
"training_command", "metrics"}``.
"""
from __future__ import annotations

from pathlib import Path

import torch
import torch.nn as nn
import torch.nn.functional as F

from mono3d_ros.depth.checkpoint import read_torch_file
from mono3d_ros.errors import UserError
from mono3d_ros.labels import NUM_SSC_CLASSES
from mono3d_ros.occupancy.encoder import FeatureNet

FORMAT = "mono3d_ros.segmenter"
ARCH = dict(num_layers=18, base_width=16, decoder_channels=(8, 16, 32, 64, 128))


class Segmenter(nn.Module):
    """RGB (B, 3, H, W) in [0, 1] -> class logits (B, C, H, W) over the SSCBench unified classes."""

    def __init__(self, num_classes: int = NUM_SSC_CLASSES) -> None:
        super().__init__()
        self.num_classes = num_classes
        self.net = FeatureNet(num_classes, **ARCH)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.net(image)

    @torch.no_grad()
    def predict(self, image: torch.Tensor) -> torch.Tensor:
        """Class ids (B, H, W) int64."""
        return self(image).argmax(dim=1)


def one_hot(labels: torch.Tensor, num_classes: int = NUM_SSC_CLASSES) -> torch.Tensor:
    """Class ids (B, H, W) -> one-hot (B, C, H, W) float; ids >= num_classes (e.g. 255) give all zeros."""
    valid = labels < num_classes
    oh = F.one_hot(labels.long().clamp(max=num_classes - 1), num_classes).permute(0, 3, 1, 2).float()
    return oh * valid[:, None].float()


def save_segmenter(model: Segmenter, path: Path, training_command: str = "", metrics: dict | None = None) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"format": FORMAT, "num_classes": model.num_classes, "state": model.state_dict(),
                "training_command": training_command, "metrics": metrics or {}}, path)


def load_segmenter(path: Path) -> Segmenter:
    """A frozen (eval, no grad) segmenter from a checkpoint file."""
    ckpt = read_torch_file(path, "segmenter checkpoint")
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise UserError(f"{path} is not a mono3d_ros segmenter checkpoint")
    model = Segmenter(ckpt["num_classes"])
    model.load_state_dict(ckpt["state"])
    model.eval().requires_grad_(False)
    return model


__all__ = ["Segmenter", "one_hot", "save_segmenter", "load_segmenter"]
