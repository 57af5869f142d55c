"""Geometric building blocks for view synthesis (one small job each), tensors in the usual layouts.

Pixel convention as :mod:`mono3d_ros.camera`: integer pixel coordinates are pixel centres, so sampling with
``grid_sample(align_corners=False)`` at ``u -> (u + 0.5) / W * 2 - 1`` hits pixel centres exactly (an identity
warp reproduces the image bit for bit).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def disp_to_depth(disp: torch.Tensor, min_depth: float = 0.1, max_depth: float = 100.0
                  ) -> tuple[torch.Tensor, torch.Tensor]:
    """Sigmoid output -> (scaled disparity, depth) with depth in [min_depth, max_depth] (Monodepth2)."""
    min_disp, max_disp = 1.0 / max_depth, 1.0 / min_depth
    scaled = min_disp + (max_disp - min_disp) * disp
    return scaled, 1.0 / scaled


def rot_from_axisangle(axisangle: torch.Tensor) -> torch.Tensor:
    """(B, 1, 3) or (B, 3) axis-angle -> (B, 4, 4) homogeneous rotation (Rodrigues)."""
    aa = axisangle.reshape(-1, 3)
    angle = aa.norm(dim=1, keepdim=True)
    axis = aa / (angle + 1e-7)
    c, s = torch.cos(angle), torch.sin(angle)
    x, y, z = axis[:, 0:1], axis[:, 1:2], axis[:, 2:3]
    C = 1 - c
    R = torch.stack([
        x * x * C + c, x * y * C - z * s, x * z * C + y * s,
        y * x * C + z * s, y * y * C + c, y * z * C - x * s,
        z * x * C - y * s, z * y * C + x * s, z * z * C + c,
    ], dim=1).view(-1, 3, 3)
    T = torch.eye(4, dtype=aa.dtype, device=aa.device).repeat(aa.shape[0], 1, 1)
    T[:, :3, :3] = R
    return T


def get_translation_matrix(translation: torch.Tensor) -> torch.Tensor:
    """(B, 1, 3) or (B, 3) translation -> (B, 4, 4) homogeneous translation."""
    t = translation.reshape(-1, 3)
    T = torch.eye(4, dtype=t.dtype, device=t.device).repeat(t.shape[0], 1, 1)
    T[:, :3, 3] = t
    return T


def transformation_from_parameters(axisangle: torch.Tensor, translation: torch.Tensor,
                                   invert: bool = False) -> torch.Tensor:
    """Pose net output -> (B, 4, 4) camera motion; ``invert`` gives the inverse motion (Monodepth2 convention:
    ``R @ T`` forward, ``R^T @ (-t)`` inverted)."""
    R = rot_from_axisangle(axisangle)
    t = translation.reshape(-1, 3)
    if invert:
        R = R.transpose(1, 2)
        t = -t
    return R @ get_translation_matrix(t) if invert else get_translation_matrix(t) @ R


def pixel_grid(height: int, width: int, device: torch.device | None = None) -> torch.Tensor:
    """(3, H*W) homogeneous pixel-centre coordinates (u, v, 1), row-major."""
    v, u = torch.meshgrid(torch.arange(height, dtype=torch.float32, device=device),
                          torch.arange(width, dtype=torch.float32, device=device), indexing="ij")
    return torch.stack([u.reshape(-1), v.reshape(-1), torch.ones(height * width, device=device)])


class BackprojectDepth(nn.Module):
    """Depth (B, 1, H, W) and inverse intrinsics (B, 3|4, 3|4) -> homogeneous camera points (B, 4, H*W)."""

    def __init__(self, height: int, width: int) -> None:
        super().__init__()
        self.register_buffer("pix", pixel_grid(height, width), persistent=False)

    def forward(self, depth: torch.Tensor, inv_K: torch.Tensor) -> torch.Tensor:
        rays = inv_K[:, :3, :3] @ self.pix
        points = rays * depth.reshape(depth.shape[0], 1, -1)
        return torch.cat([points, torch.ones_like(points[:, :1])], 1)


class Project3D(nn.Module):
    """Homogeneous points (B, 4, N), intrinsics K (B, 3|4, 3|4) and motion T (B, 4, 4) -> sampling grid
    (B, H, W, 2) in grid_sample's [-1, 1] coordinates (``align_corners=False``)."""

    def __init__(self, height: int, width: int, eps: float = 1e-7) -> None:
        super().__init__()
        self.height, self.width, self.eps = height, width, eps

    def forward(self, points: torch.Tensor, K: torch.Tensor, T: torch.Tensor) -> torch.Tensor:
        cam = (T @ points)[:, :3]
        pix = K[:, :3, :3] @ cam
        uv = pix[:, :2] / (pix[:, 2:3] + self.eps)
        uv = uv.view(-1, 2, self.height, self.width).permute(0, 2, 3, 1)
        scale = torch.tensor([2.0 / self.width, 2.0 / self.height], dtype=uv.dtype, device=uv.device)
        return (uv + 0.5) * scale - 1.0


class Warp(nn.Module):
    """Synthesise the target view from a source image: ``Warp(H, W)(source, depth_t, K, T_t_to_s)``.

    ``T`` maps target-camera points into the source camera.  Samples outside the source image take the
    border value, as Monodepth2.
    """

    def __init__(self, height: int, width: int) -> None:
        super().__init__()
        self.backproject = BackprojectDepth(height, width)
        self.project = Project3D(height, width)

    def forward(self, source: torch.Tensor, depth: torch.Tensor, K: torch.Tensor, T: torch.Tensor) -> torch.Tensor:
        grid = self.project(self.backproject(depth, torch.linalg.inv(K[:, :3, :3])), K, T)
        return F.grid_sample(source, grid, mode="bilinear", padding_mode="border", align_corners=False)


class SSIM(nn.Module):
    """Per-pixel SSIM dissimilarity ``(1 - SSIM) / 2`` in [0, 1] with 3x3 mean filters and reflection padding
    (Monodepth2's form).  Any (B, C, H, W) input."""

    def __init__(self, c1: float = 0.01 ** 2, c2: float = 0.03 ** 2) -> None:
        super().__init__()
        self.c1, self.c2 = c1, c2
        self.pool = nn.AvgPool2d(3, 1)
        self.pad = nn.ReflectionPad2d(1)

    def forward(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        c = x.shape[1]
        x, y = self.pad(x), self.pad(y)
        # one pooling call over the five stacked statistics (cheaper than five calls on CPU)
        mu_x, mu_y, xx, yy, xy = self.pool(torch.cat([x, y, x * x, y * y, x * y], 1)).split(c, 1)
        sigma_x, sigma_y, sigma_xy = xx - mu_x ** 2, yy - mu_y ** 2, xy - mu_x * mu_y
        n = (2 * mu_x * mu_y + self.c1) * (2 * sigma_xy + self.c2)
        d = (mu_x ** 2 + mu_y ** 2 + self.c1) * (sigma_x + sigma_y + self.c2)
        return torch.clamp((1 - n / d) / 2, 0, 1)
