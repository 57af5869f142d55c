"""View-consistent pseudo-label refinement (MT-Occ 7.3.4).

The source view's pseudo labels are warped into the target view with the target's absolute depth and
the relative pose (nearest neighbour, labels are not interpolated); a target pixel keeps its pseudo
label only where the warped label agrees, every other pixel (disagreeing, no depth, or not seen by the
source) becomes 255 (ignored), as in eq. 7.13.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

from mono3d_ros.depth.layers import BackprojectDepth, Project3D
from mono3d_ros.labels import SSC_INVALID


def warp_labels(source_labels: torch.Tensor, target_depth: torch.Tensor, K_target: torch.Tensor,
                K_source: torch.Tensor, target_to_source: torch.Tensor) -> torch.Tensor:
    """Source labels (H, W) seen from the target view with its z-depth (H, W) in metres (same image size).

    ``target_to_source`` (4, 4) maps target-camera points into the source camera.  Pixels without a
    finite positive depth or projecting outside the source image get 255.
    """
    H, W = target_depth.shape
    if source_labels.shape != target_depth.shape:
        raise ValueError(f"source labels {tuple(source_labels.shape)} and target depth {(H, W)} differ in size")
    depth = torch.nan_to_num(target_depth, nan=0.0).float()
    points = BackprojectDepth(H, W)(depth[None, None], torch.linalg.inv(K_target.float())[None])
    grid = Project3D(H, W)(points, K_source.float()[None], target_to_source.float()[None])
    cam_z = (target_to_source.float()[None] @ points)[:, 2].reshape(H, W)
    warped = F.grid_sample(source_labels.float()[None, None], grid, mode="nearest", padding_mode="zeros",
                           align_corners=False)[0, 0].round().long()
    outside = (grid[0].abs() > 1).any(dim=-1) | (cam_z <= 1e-3) | ~(depth > 0)
    return warped.masked_fill(outside, SSC_INVALID)


def refine_labels(target_labels: torch.Tensor, warped: torch.Tensor) -> torch.Tensor:
    """Target pseudo labels (H, W) kept where the warped source labels agree, 255 elsewhere."""
    keep = (warped == target_labels.long()) & (target_labels.long() != SSC_INVALID)
    return torch.where(keep, target_labels.long(), torch.full_like(warped, SSC_INVALID))


__all__ = ["warp_labels", "refine_labels"]
