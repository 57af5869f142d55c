"""The occupancy checkpoint: one ``torch.save`` file that rebuilds the model (and its segmenter).

Layout (version 1)::

    {"format": "mono3d_ros.occupancy", "version": 1,
     "config": OccupancyConfig.to_dict(), "state": model state dict,
     "segmenter": segmenter state dict or None (needed when the config fuses semantics),
     "input_size": [width, height], "threshold": float (density cut-off chosen at training),
     "training_command": str, "step": int, "epoch": int, "metrics": {...},
     "camera_K": 3x3 intrinsics of the training front camera at input_size (warm-up layout; optional),
     "optimizer": state dict or absent (training checkpoints only, for --resume)}
"""
from __future__ import annotations

from pathlib import Path

import torch

from mono3d_ros.depth.checkpoint import read_torch_file
from mono3d_ros.errors import UserError
from mono3d_ros.occupancy.config import OccupancyConfig
from mono3d_ros.occupancy.model import OccupancyNet
from mono3d_ros.occupancy.segmenter import Segmenter

FORMAT = "mono3d_ros.occupancy"
VERSION = 1


def save_checkpoint(path: Path, model: OccupancyNet, segmenter: Segmenter | None, input_size: tuple[int, int],
                    threshold: float, **meta) -> None:
    """Write the model, its segmenter and ``meta`` (step, epoch, metrics, optimizer, training_command)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {"format": FORMAT, "version": VERSION, "config": model.cfg.to_dict(), "state": model.state_dict(),
               "segmenter": None if segmenter is None else segmenter.state_dict(),
               "input_size": list(input_size), "threshold": float(threshold), **meta}
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)  # never leave a half-written checkpoint behind


def export_checkpoint(src: Path, dst: Path) -> None:
    """A release copy of a training checkpoint: no optimizer state, weights stored as float16 (half the size;
    :func:`build_model` loads them back as float32)."""
    ckpt = read_checkpoint(src)
    ckpt.pop("optimizer", None)
    for part in ("state", "segmenter"):
        if ckpt.get(part) is not None:
            ckpt[part] = {k: (v.half() if v.is_floating_point() else v) for k, v in ckpt[part].items()}
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    torch.save(ckpt, dst)


def read_checkpoint(path: Path) -> dict:
    """The raw checkpoint dict, checked for format and version."""
    ckpt = read_torch_file(path, "occupancy checkpoint")
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT or ckpt.get("version") != VERSION:
        raise UserError(f"{path} is not a mono3d_ros occupancy checkpoint (version {VERSION})")
    return ckpt


def build_model(ckpt: dict) -> tuple[OccupancyNet, Segmenter | None]:
    """Model (eval mode) and segmenter (frozen, or None) of a checkpoint dict."""
    model = OccupancyNet(OccupancyConfig.from_dict(ckpt["config"]))
    model.load_state_dict({k: v.float() for k, v in ckpt["state"].items()})
    model.eval()
    segmenter = None
    if ckpt.get("segmenter") is not None:
        segmenter = Segmenter(model.cfg.num_classes)
        segmenter.load_state_dict({k: v.float() for k, v in ckpt["segmenter"].items()})
        segmenter.eval().requires_grad_(False)
    return model, segmenter


__all__ = ["save_checkpoint", "export_checkpoint", "read_checkpoint", "build_model", "FORMAT", "VERSION"]
