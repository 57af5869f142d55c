"""Import a Monodepth2 weights folder (``encoder.pth``, ``depth.pth``, optional ``pose_encoder.pth``, ``pose.pth``).

Those files hold plain state dicts with torchvision names under ``encoder.`` (including the unused ImageNet
``encoder.fc.*``, dropped here) and, in ``encoder.pth`` only, the extra keys ``height``, ``width`` and
``use_stereo``.  The architecture (ResNet depth, width, decoder channels) is read from the tensor shapes.
Monodepth2 trains on KITTI with normalised intrinsics fx = 0.58 (so f = 0.58 x input width pixels) and a
camera 1.65 m above the road; those are the defaults for the scale-alignment metadata.
"""
from __future__ import annotations

from pathlib import Path

import torch

from mono3d_ros.depth.checkpoint import DepthCheckpoint, read_torch_file
from mono3d_ros.depth.model import Architecture
from mono3d_ros.depth.networks.resnet import MONODEPTH2_NORMALISATION
from mono3d_ros.errors import UserError

ENCODER_EXTRA_KEYS = ("height", "width", "use_stereo")
KITTI_FX_NORMALISED = 0.58
KITTI_CAMERA_HEIGHT_M = 1.65


def _tensors(folder: Path, name: str, drop: tuple[str, ...] = ()) -> dict[str, torch.Tensor]:
    data = read_torch_file(folder / name, "Monodepth2 weights")
    if not isinstance(data, dict):
        raise UserError(f"{folder / name} is not a Monodepth2 state dict")
    return {k: v for k, v in data.items()
            if k not in drop and not k.startswith("encoder.fc.") and isinstance(v, torch.Tensor)}


def _encoder_layout(sd: dict[str, torch.Tensor], path: Path) -> tuple[int, int]:
    """(ResNet depth, base width) from an encoder state dict."""
    if "encoder.conv1.weight" not in sd:
        raise UserError(f"{path} has no encoder.conv1.weight: not a Monodepth2 ResNet encoder")
    width = int(sd["encoder.conv1.weight"].shape[0])
    bottleneck = "encoder.layer1.0.conv3.weight" in sd
    blocks3 = len({k.split(".")[2] for k in sd if k.startswith("encoder.layer3.")})
    if bottleneck:
        return 50, width
    return (18 if blocks3 == 2 else 34), width


def load_monodepth2(folder: str | Path, focal_px: float | None = None,
                    camera_height_m: float = KITTI_CAMERA_HEIGHT_M) -> DepthCheckpoint:
    """A :class:`DepthCheckpoint` (disparity head, min/max depth 0.1/100) from a Monodepth2 folder.

    ``focal_px``: source focal length at the training input width (default 0.58 x width, KITTI).
    """
    folder = Path(folder)
    raw = read_torch_file(folder / "encoder.pth", "Monodepth2 weights")
    if not isinstance(raw, dict) or "width" not in raw or "height" not in raw:
        raise UserError(f"{folder / 'encoder.pth'} lacks the 'width'/'height' entries of a Monodepth2 encoder.pth")
    width, height = int(raw["width"]), int(raw["height"])
    encoder = _tensors(folder, "encoder.pth", ENCODER_EXTRA_KEYS)
    depth = _tensors(folder, "depth.pth")
    num_layers, base_width = _encoder_layout(encoder, folder / "encoder.pth")
    try:
        channels = tuple(int(depth[f"decoder.{2 * (4 - i) + 1}.conv.conv.weight"].shape[0]) for i in range(5))
    except KeyError:
        raise UserError(f"{folder / 'depth.pth'} lacks decoder.<i>.conv.conv.weight: not a Monodepth2 depth decoder")
    scales = tuple(s for s in range(4) if f"decoder.{10 + s}.conv.weight" in depth)
    arch = Architecture(num_layers, base_width, channels, "disparity", 0.1, 100.0, MONODEPTH2_NORMALISATION, scales)
    state = {"encoder": encoder, "depth": depth}
    if (folder / "pose_encoder.pth").exists() and (folder / "pose.pth").exists():
        state["pose_encoder"] = _tensors(folder, "pose_encoder.pth")
        state["pose"] = _tensors(folder, "pose.pth")
        pose_layout = _encoder_layout(state["pose_encoder"], folder / "pose_encoder.pth")
        if pose_layout != (num_layers, base_width):
            raise UserError(f"{folder}: pose encoder ResNet-{pose_layout[0]} differs from depth encoder "
                            f"ResNet-{num_layers}; not supported")
    ckpt = DepthCheckpoint(arch, (width, height), focal_px if focal_px else KITTI_FX_NORMALISED * width,
                           camera_height_m, state, training_command=f"imported from Monodepth2 folder {folder}",
                           extra={"use_stereo": bool(raw.get("use_stereo", False))})
    ckpt.build_depth()
    if ckpt.has_pose:
        ckpt.build_pose()
    return ckpt
