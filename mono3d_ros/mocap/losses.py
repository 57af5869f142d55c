"""Loss terms shared by the three MoCap stages (robustifiers in :mod:`mono3d_ros.mocap.robust`)."""
from __future__ import annotations

import roma
import torch

from mono3d_ros.mocap.projection import project
from mono3d_ros.mocap.robust import gmof


def reprojection(keypoints_3d: torch.Tensor, target: torch.Tensor, K: torch.Tensor, rho: float = 100.0,
                 min_score: float = 0.3) -> torch.Tensor:
    """Confidence-weighted Geman-McClure reprojection energy (B,) in px^2.

    keypoints_3d (B, J, 3) camera frame; target (B, J, 3) or (J, 3) = u, v, score; scores below ``min_score`` are 0.
    """
    target = target.expand(keypoints_3d.shape[0], -1, -1) if target.dim() == 2 else target
    score = torch.where(target[..., 2] >= min_score, target[..., 2], torch.zeros_like(target[..., 2]))
    residual = project(keypoints_3d, K) - target[..., :2]
    return (score[..., None] * gmof(residual, rho)).sum((-1, -2))


def reprojection_error_px(keypoints_3d: torch.Tensor, target: torch.Tensor, K: torch.Tensor,
                          min_score: float = 0.3) -> torch.Tensor:
    """Mean pixel distance (B,) over the keypoints with score >= ``min_score``."""
    target = target.expand(keypoints_3d.shape[0], -1, -1) if target.dim() == 2 else target
    valid = (target[..., 2] >= min_score).to(keypoints_3d.dtype)
    dist = (project(keypoints_3d, K) - target[..., :2]).norm(dim=-1)
    return (valid * dist).sum(-1) / valid.sum(-1).clamp(min=1)


def orientation_change(global_orient: torch.Tensor, previous: torch.Tensor) -> torch.Tensor:
    """(B,) squared Frobenius distance of the rotation matrices (smooth, no wrap-around of the angle)."""
    return (roma.rotvec_to_rotmat(global_orient) - roma.rotvec_to_rotmat(previous)).square().sum((-1, -2))
