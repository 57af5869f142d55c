"""Short real clips stored as numbered PNG/JPEG frames plus an ``intrinsics.txt`` (fx fy cx cy).

This is the layout of the DeepV2D KITTI demo clips (1088 x 192 frames, consecutive at 10 Hz).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.errors import UserError

FRAME_SUFFIXES = (".png", ".jpg", ".jpeg")


@dataclass(frozen=True)
class ImageClip:
    frames: list[np.ndarray]   # H x W x 3 uint8 RGB, temporal order
    camera: PinholeCamera


def load_image_clip(folder: str | Path) -> ImageClip:
    """Frames sorted by file name and the camera from ``intrinsics.txt`` (4 numbers: fx fy cx cy)."""
    folder = Path(folder)
    paths = sorted(p for p in folder.iterdir() if p.suffix.lower() in FRAME_SUFFIXES) if folder.is_dir() else []
    if not paths:
        raise UserError(f"{folder}: no image frames found")
    try:
        fx, fy, cx, cy = np.loadtxt(folder / "intrinsics.txt").ravel()[:4]
    except (OSError, ValueError) as exc:
        raise UserError(f"{folder / 'intrinsics.txt'}: cannot read fx fy cx cy ({exc})") from None
    frames = []
    for path in paths:
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise UserError(f"{path}: cannot read image")
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    h, w = frames[0].shape[:2]
    return ImageClip(frames, PinholeCamera(np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]]), w, h))
