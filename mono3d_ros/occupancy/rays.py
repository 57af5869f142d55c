"""Patch ray sampling in the loss views (8x8 patches; uniform or semantic-guided class-balanced).

Pixel convention as :class:`mono3d_ros.camera.PinholeCamera`: integer coordinates are pixel centres.
"""
from __future__ import annotations

import torch

from mono3d_ros.labels import SSC_INVALID
from mono3d_ros.occupancy.sampling import unit


def uniform_patch_corners(height: int, width: int, num: int, patch: int,
                          generator: torch.Generator | None = None) -> torch.Tensor:
    """Top-left corners (num, 2) as (x, y) of patches lying fully inside the image."""
    x = torch.randint(0, width - patch + 1, (num,), generator=generator)
    y = torch.randint(0, height - patch + 1, (num,), generator=generator)
    return torch.stack([x, y], dim=-1)


def balanced_patch_corners(labels: torch.Tensor, num: int, patch: int,
                           generator: torch.Generator | None = None) -> torch.Tensor:
    """Corners (num, 2) of patches centred on pixels of classes drawn with equal probability.

    Every valid class present in ``labels`` (H, W) is equally likely (MT-Occ semantic-guided sampling);
    within a class, pixels are uniform.  Patches are clamped to stay inside the image.
    """
    H, W = labels.shape
    flat = labels.reshape(-1).long()
    present = torch.unique(flat[flat != SSC_INVALID])
    if present.numel() == 0:
        return uniform_patch_corners(H, W, num, patch, generator)
    chosen = present[torch.randint(0, present.numel(), (num,), generator=generator)]
    # a random pixel of each chosen class: random scores, max over the class's pixels
    scores = torch.rand(num, flat.numel(), generator=generator)
    scores[flat[None, :] != chosen[:, None]] = -1.0
    idx = scores.argmax(dim=1)
    cx, cy = idx % W, idx // W
    x = (cx - patch // 2).clamp(0, W - patch)
    y = (cy - patch // 2).clamp(0, H - patch)
    return torch.stack([x, y], dim=-1)


def patch_pixels(corners: torch.Tensor, patch: int) -> torch.Tensor:
    """Integer pixel coordinates (P, patch*patch, 2) as (x, y), row-major inside each patch."""
    dy, dx = torch.meshgrid(torch.arange(patch), torch.arange(patch), indexing="ij")
    offsets = torch.stack([dx.reshape(-1), dy.reshape(-1)], dim=-1)
    return corners[:, None, :] + offsets[None]


def pixel_rays(pixels: torch.Tensor, K: torch.Tensor, cam_to_ref: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Rays through pixels (..., 2) of a camera (K 3x3, pose 4x4 camera -> reference frame).

    Returns origins (..., 3) and unit directions (..., 3) in the reference frame, and ``z_per_t`` (...,),
    the camera z-depth per unit distance along each ray (to convert rendered distance into z-depth).
    """
    ones = torch.ones_like(pixels[..., :1], dtype=K.dtype)
    rays_cam = torch.cat([pixels.to(K.dtype), ones], dim=-1) @ torch.linalg.inv(K).T
    dirs_cam = unit(rays_cam)
    dirs = dirs_cam @ cam_to_ref[:3, :3].T
    origins = cam_to_ref[:3, 3].expand_as(dirs)
    return origins, dirs, dirs_cam[..., 2]


def view_overlap(K: torch.Tensor, cam_to_ref: torch.Tensor, height: int, width: int,
                 distances: tuple[float, ...] = (4.0, 8.0, 16.0, 32.0), step: int = 8) -> torch.Tensor:
    """Fraction (V,) of each view's rays (every ``step`` pixels, at ``distances`` metres) inside view 0's image.

    Views that never see the encoded frustum (e.g. side cameras yawed by 90 degrees) give no valid ray or
    colour sample; training leaves them out of the loss/render split.
    """
    ys, xs = torch.meshgrid(torch.arange(0, height, step), torch.arange(0, width, step), indexing="ij")
    pix = torch.stack([xs, ys], -1).reshape(-1, 2)
    ref_to_cam0 = torch.linalg.inv(cam_to_ref[0])
    out = []
    for v in range(len(K)):
        o, d, _ = pixel_rays(pix, K[v], cam_to_ref[v])
        pts = (o[:, None] + torch.tensor(distances)[None, :, None] * d[:, None]).reshape(-1, 3)
        cam = pts @ ref_to_cam0[:3, :3].T + ref_to_cam0[:3, 3]
        uv = (cam @ K[0].T)[:, :2] / cam[:, 2:].clamp(min=1e-3)
        inside = (cam[:, 2] > 1e-3) & (uv[:, 0] >= -0.5) & (uv[:, 0] < width - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] < height - 0.5)
        out.append(inside.float().mean())
    return torch.stack(out)


def gather_patches(image: torch.Tensor, pixels: torch.Tensor) -> torch.Tensor:
    """Values (P, patch*patch, C) of an image (C, H, W) at integer pixels (P, patch*patch, 2)."""
    return image[:, pixels[..., 1], pixels[..., 0]].permute(1, 2, 0)


__all__ = ["uniform_patch_corners", "balanced_patch_corners", "patch_pixels", "pixel_rays", "view_overlap",
           "gather_patches"]
