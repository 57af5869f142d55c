"""Pixel-aligned feature lookup and positional encoding of query points (S4C/BTS ``sample_features``).

A camera-frame point ``x`` (OpenCV optical frame of the encoded view) is projected with the intrinsics
normalised to [-1, 1] (``fx' = 2 fx / W``, ``cx' = 2 (cx + 0.5) / W - 1``; the +0.5 makes pixel centres land
on ``grid_sample``'s ``align_corners=False`` centres, see :func:`normalise_intrinsics`), its feature is
bilinearly sampled with border padding, and the NeRF positional encoding of ``(u, v, z~)`` with the scaled
inverse depth ``z~ = 2 (1/z - 1/z_far) / (1/z_near - 1/z_far) - 1`` is appended.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F


def normalise_intrinsics(K: torch.Tensor, width: int, height: int) -> torch.Tensor:
    """Intrinsics (..., 3, 3) in pixels -> intrinsics mapping to normalised image coordinates in [-1, 1].

    S4C uses ``cx' = 2 cx / W - 1`` with its own pixel-corner convention; with ROS/OpenCV pixel centres
    (first pixel centre at 0) the same image edge-to-edge mapping needs ``2 (cx + 0.5) / W - 1``.
    """
    Kn = K.clone()
    Kn[..., 0, 0] = 2.0 * K[..., 0, 0] / width
    Kn[..., 1, 1] = 2.0 * K[..., 1, 1] / height
    Kn[..., 0, 1] = 2.0 * K[..., 0, 1] / width
    Kn[..., 0, 2] = 2.0 * (K[..., 0, 2] + 0.5) / width - 1.0
    Kn[..., 1, 2] = 2.0 * (K[..., 1, 2] + 0.5) / height - 1.0
    return Kn


def project_normalised(points: torch.Tensor, K_norm: torch.Tensor,
                       min_depth: float = 1e-3) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Project camera-frame points (B, N, 3) with normalised intrinsics (B, 3, 3).

    Returns ``uv`` (B, N, 2) in [-1, 1] inside the image, depth ``z`` (B, N) and ``invalid`` (B, N): behind
    the camera (z <= min_depth) or outside the image (|u| > 1 or |v| > 1).
    """
    z = points[..., 2]
    safe_z = z.clamp(min=min_depth)
    proj = torch.einsum("bij,bnj->bni", K_norm, points)
    uv = proj[..., :2] / safe_z[..., None]
    invalid = (z <= min_depth) | (uv.abs() > 1.0).any(dim=-1)
    return uv, z, invalid


def sample_features(feature_map: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
    """Bilinear lookup of a feature map (B, C, H, W) at normalised coordinates (B, N, 2) -> (B, N, C)."""
    grid = uv[:, :, None, :].to(feature_map.dtype)
    sampled = F.grid_sample(feature_map, grid, mode="bilinear", padding_mode="border", align_corners=False)
    return sampled[..., 0].transpose(1, 2)


def inverse_depth_code(z: torch.Tensor, z_near: float, z_far: float) -> torch.Tensor:
    """Inverse depth scaled so that z_near -> 1 and z_far -> -1 (S4C ``inv_z``)."""
    inv = 1.0 / z.clamp(min=1e-3)
    return 2.0 * (inv - 1.0 / z_far) / (1.0 / z_near - 1.0 / z_far) - 1.0


def positional_encoding(x: torch.Tensor, num_freqs: int = 6, freq_factor: float = 1.5,
                        include_input: bool = True) -> torch.Tensor:
    """NeRF encoding (..., D) -> (..., D (1 + 2 num_freqs)): ``[x, sin(f_0 x), cos(f_0 x), sin(f_1 x), ...]``.

    ``f_k = freq_factor 2^k``; each ``sin``/``cos`` block holds all D inputs.  Every column is one input
    times a frequency plus a phase (``cos(a) = sin(a + pi/2)``), so all of them come from one small matrix
    product (the identity block gives ``x`` itself) and one in-place ``sin``: 3x faster than broadcasting.
    """
    D = x.shape[-1]
    inc = int(include_input)
    cols = D * (inc + 2 * num_freqs)
    scale = torch.zeros(D, cols, dtype=x.dtype, device=x.device)
    phase = torch.zeros(cols, dtype=x.dtype, device=x.device)
    eye = torch.eye(D, dtype=x.dtype, device=x.device)
    if include_input:
        scale[:, :D] = eye
    for k in range(num_freqs):
        for part in range(2):  # sin, cos
            start = D * (inc + 2 * k + part)
            scale[:, start:start + D] = eye * (freq_factor * 2.0 ** k)
            phase[start:start + D] = part * math.pi / 2
    enc = torch.addmm(phase, x.reshape(-1, D), scale).reshape(*x.shape[:-1], cols)
    enc[..., inc * D:].sin_()
    return enc


def encoding_dim(num_freqs: int = 6, include_input: bool = True, dims: int = 3) -> int:
    """Width of :func:`positional_encoding` for ``dims`` inputs."""
    return dims * (2 * num_freqs + int(include_input))


def point_code(uv: torch.Tensor, z: torch.Tensor, z_near: float, z_far: float,
               num_freqs: int = 6, freq_factor: float = 1.5) -> torch.Tensor:
    """Positional encoding of (u, v, scaled inverse depth) (B, N, 39 for 6 frequencies)."""
    xyz = torch.cat([uv, inverse_depth_code(z, z_near, z_far)[..., None]], dim=-1)
    return positional_encoding(xyz, num_freqs, freq_factor)


def unit(x: torch.Tensor) -> torch.Tensor:
    """Vectors normalised along the last axis."""
    return x / x.norm(dim=-1, keepdim=True).clamp(min=1e-12)


__all__ = ["normalise_intrinsics", "project_normalised", "sample_features", "inverse_depth_code",
           "positional_encoding", "encoding_dim", "point_code", "unit"]
