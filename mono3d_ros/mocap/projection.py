"""Pinhole projection of camera-frame points in torch (the differentiable twin of ``PinholeCamera.project``)."""
from __future__ import annotations

import torch

from mono3d_ros.camera import PinholeCamera


def intrinsics(camera: PinholeCamera, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    return torch.as_tensor(camera.K, dtype=dtype)


def project(points: torch.Tensor, K: torch.Tensor, min_depth: float = 1e-3) -> torch.Tensor:
    """Pixels (..., N, 2) of camera-frame points (..., N, 3); depths are clamped to ``min_depth`` (no distortion)."""
    z = points[..., 2:3].clamp(min=min_depth)
    xy = points[..., :2] / z
    return torch.stack([K[0, 0] * xy[..., 0] + K[0, 2], K[1, 1] * xy[..., 1] + K[1, 2]], dim=-1)
