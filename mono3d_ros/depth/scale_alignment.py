"""Scale alignment by focal length and camera height (thesis sec. 6.3.3-6.3.4; IMPLEMENTATION_NOTES 1.6).

A depth network trained on a source camera (focal ``f_s`` px at its input width, height ``h_s`` m above the
ground) reads metric depth off image rows: a ground point at row ``v`` lies at ``Z = f h / (v - c_y)``.
Resizing the target image by ``s = (f_s / f_t) (h_s / h_t)`` makes its focal ``f_t s = f_s h_s / h_t`` so the
product ``f h`` equals the source's and rows map to the same metric depths.  No rescaling of the predicted depth
is needed afterwards.

Input size: ``W = floor(W_img s / m) m``, ``H = floor(H_img s / m) m`` (``m`` = encoder stride 32), optionally
capped by ``max_size``.  The original image is cropped to ``(round(W / s), round(H / s))``, bottom-aligned and
horizontally centred (the ground stays in view), then resized to ``(W, H)``.  Unlike the authors' code the crop
*is* applied to K (``PinholeCamera.cropped`` then ``scaled``), so warping in the self-supervised branch and the
published point cloud use the intrinsics of the pixels the network actually saw.

Switching a factor off sets it to 1: with neither, the image goes in at its own resolution (cropped to the
stride), which is what a plain deployment of the source model does.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.errors import UserError


@dataclass(frozen=True)
class AlignmentPlan:
    """How one camera's images become network input, and how network depth maps back."""

    camera: PinholeCamera          # the incoming image's camera
    crop: tuple[int, int, int, int]  # left, top, width, height in original pixels
    input_size: tuple[int, int]    # network input (W, H)
    scale: float                   # network pixels per original pixel (horizontal)
    net_camera: PinholeCamera      # intrinsics at the network input

    def image_to_input(self, image: np.ndarray) -> torch.Tensor:
        """(H, W, 3) uint8 RGB -> (1, 3, H_net, W_net) float in [0, 1]."""
        if image.shape[:2] != (self.camera.height, self.camera.width):
            raise ValueError(f"image {image.shape[1]}x{image.shape[0]} does not match the camera "
                             f"{self.camera.width}x{self.camera.height}")
        left, top, w, h = self.crop
        crop = image[top:top + h, left:left + w]
        W, H = self.input_size
        interp = cv2.INTER_AREA if W < w else cv2.INTER_LINEAR
        resized = cv2.resize(np.ascontiguousarray(crop), (W, H), interpolation=interp)
        return torch.from_numpy(resized).permute(2, 0, 1)[None].float().div_(255.0)

    def depth_to_image(self, depth: np.ndarray) -> np.ndarray:
        """Network depth (H_net, W_net) -> float32 depth at the original resolution, NaN outside the crop."""
        left, top, w, h = self.crop
        out = np.full((self.camera.height, self.camera.width), np.nan, np.float32)
        out[top:top + h, left:left + w] = cv2.resize(np.asarray(depth, np.float32), (w, h),
                                                     interpolation=cv2.INTER_LINEAR)
        return out


def alignment_scale(camera: PinholeCamera, source_focal_px: float, source_height_m: float,
                    target_height_m: float | None, focal: bool = True, height: bool = True) -> float:
    """The isotropic resize factor ``(f_s / f_t)(h_s / h_t)``; ``height`` needs ``target_height_m``."""
    scale = source_focal_px / camera.fx if focal else 1.0
    if height:
        if target_height_m is None or not target_height_m > 0:
            raise UserError("height alignment needs a positive camera_height (metres above the ground)")
        scale *= source_height_m / target_height_m
    return scale


def plan_alignment(camera: PinholeCamera, source_focal_px: float, source_height_m: float,
                   target_height_m: float | None, focal: bool = True, height: bool = True, multiple: int = 32,
                   max_size: tuple[int, int] | None = None) -> AlignmentPlan:
    """Crop, input size and network intrinsics for ``camera`` (see the module docstring for the rule)."""
    s = alignment_scale(camera, source_focal_px, source_height_m, target_height_m, focal, height)
    W = int(camera.width * s) // multiple * multiple
    H = int(camera.height * s) // multiple * multiple
    if max_size is not None:
        W = min(W, max_size[0] // multiple * multiple)
        H = min(H, max_size[1] // multiple * multiple)
    if W < 2 * multiple or H < 2 * multiple:  # the decoder's reflection padding needs 2 rows at stride 32
        raise UserError(f"scale alignment shrinks the {camera.width}x{camera.height} image by {s:.3f}, below the "
                        f"network's {2 * multiple} px minimum: check focal length and camera_height")
    cw, ch = min(camera.width, round(W / s)), min(camera.height, round(H / s))
    left, top = (camera.width - cw) // 2, camera.height - ch
    return AlignmentPlan(camera, (left, top, cw, ch), (W, H), s, camera.cropped(left, top, cw, ch).scaled(W, H))
