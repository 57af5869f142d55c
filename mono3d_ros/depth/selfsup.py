"""Monodepth2-style view-synthesis objective, shared by source training and the TTA self-supervised branch.

For a target frame and source frames at temporal offsets (-1 and/or +1): depth of the target at every decoder
scale (upsampled to full resolution, Monodepth2 v2), pose target->source from the pose net with frames in
temporal order (inverted for past sources), warp, then the per-pixel minimum photometric error over sources
with auto-masking, plus ``smoothness / 2**scale`` edge-aware smoothness on mean-normalised disparity.

Optional metric anchor (source training only, a documented deviation from Monodepth2): with ``anchor_weight``
> 0 and an ``anchor`` depth map (a frozen supervised teacher's prediction of the target), every scale adds
``anchor_weight * mean |log depth - log anchor|``.  Photometric training alone leaves the depth/translation
scale free, and on the simulated frames it drifts into a degenerate solution (near rows at the 0.1 m floor).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from mono3d_ros.depth.layers import Warp
from mono3d_ros.depth.losses import edge_aware_smoothness, min_reprojection, photometric_error
from mono3d_ros.depth.model import DepthNet, PoseNet


class PhotometricObjective(nn.Module):
    def __init__(self, height: int, width: int, smoothness: float = 1e-3, automask: bool = True,
                 ssim_alpha: float = 0.85, scales: tuple[int, ...] | None = None,
                 anchor_weight: float = 0.0) -> None:
        """``scales``: decoder scales that enter the loss (None: all the network outputs, as Monodepth2)."""
        super().__init__()
        self.scales = scales
        self.anchor_weight = anchor_weight
        self.warp = Warp(height, width)
        self.smoothness, self.automask, self.ssim_alpha = smoothness, automask, ssim_alpha

    def forward(self, depth_net: DepthNet, pose_net: PoseNet, target: torch.Tensor,
                sources: dict[int, torch.Tensor], K: torch.Tensor, anchor: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, dict[str, float]]:
        """``target`` (B, 3, H, W), ``sources`` {offset: (B, 3, H, W)}, ``K`` (B, 3, 3) at this resolution,
        ``anchor`` (B, 1, H, W) metric depth in metres (needed when ``anchor_weight`` > 0).

        Returns the loss and stats (``photometric``, ``automask`` = fraction of pixels kept, ``anchor`` = mean
        absolute log-depth difference to the anchor, when used)."""
        if not sources:
            raise ValueError("the photometric objective needs at least one source frame")
        use_anchor = self.anchor_weight > 0
        if use_anchor and anchor is None:
            raise ValueError("anchor_weight > 0 needs an anchor depth map")
        poses = {off: pose_net(src, target, invert=True) if off < 0 else pose_net(target, src)
                 for off, src in sources.items()}
        identity = [photometric_error(src, target, self.ssim_alpha) for src in sources.values()] \
            if self.automask else []
        disps = depth_net(target)
        if self.scales is not None:
            disps = {s: disps[s] for s in self.scales}
        total, photo_sum, kept, anchor_sum = target.new_zeros(()), 0.0, 0.0, 0.0
        log_anchor = torch.log(anchor.clamp_min(1e-3)) if use_anchor else None
        for scale, disp in disps.items():
            disp_full = disp if scale == 0 else F.interpolate(disp, size=target.shape[-2:], mode="bilinear",
                                                              align_corners=False)
            depth = depth_net.to_depth(disp_full)
            errors = [photometric_error(self.warp(src, depth, K, poses[off]), target, self.ssim_alpha)
                      for off, src in sources.items()]
            per_pixel, mask = min_reprojection(errors, identity)
            photo = per_pixel.mean()
            colour = target if scale == 0 else F.interpolate(target, size=disp.shape[-2:], mode="area")
            total = total + photo + self.smoothness * edge_aware_smoothness(disp, colour) / 2 ** scale
            if use_anchor:
                anchor_term = (torch.log(depth) - log_anchor).abs().mean()
                total = total + self.anchor_weight * anchor_term
                anchor_sum += float(anchor_term.detach())
            photo_sum += float(photo.detach())
            kept += float(mask.float().mean())
        n = len(disps)
        stats = {"photometric": photo_sum / n, "automask": kept / n}
        return total / n, stats | ({"anchor": anchor_sum / n} if use_anchor else {})
