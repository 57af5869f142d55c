"""Volume rendering of the density-semantic field along rays (S4C/BTS ``nerf.py``).

Distances ``t`` are along unit rays.  ``alpha_i = 1 - exp(-relu(sigma_i) delta_i)`` with the last alpha
forced to 1 (``hard_alpha_cap``: every ray terminates, so weights sum to 1), ``T_i = prod_{j<i}(1 - alpha_j)``,
weights ``w_i = T_i alpha_i``.  Colour is never predicted: it is sampled from other views at each point.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from mono3d_ros.occupancy.model import FieldOutput, FieldState, OccupancyNet


def lindisp_samples(near: float, far: float, num: int, shape: tuple[int, ...], jitter: bool = False,
                    generator: torch.Generator | None = None) -> torch.Tensor:
    """Distances (*shape, num) linear in disparity between near and far; stratified jitter if ``jitter``."""
    steps = torch.linspace(0.0, 1.0, num + 1)[:-1] if jitter else torch.linspace(0.0, 1.0, num)
    s = steps.expand(*shape, num)
    if jitter:
        s = s + torch.rand(*shape, num, generator=generator) / num
    return 1.0 / (1.0 / near * (1.0 - s) + 1.0 / far * s)


def ray_weights(sigma: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Compositing weights (..., S) of densities and sorted distances (..., S) along each ray."""
    delta = torch.diff(t, dim=-1)
    alpha = 1.0 - torch.exp(-torch.relu(sigma[..., :-1]) * delta)
    alpha = torch.cat([alpha, torch.ones_like(alpha[..., :1])], dim=-1)
    trans = torch.cumprod(torch.cat([torch.ones_like(alpha[..., :1]), 1.0 - alpha[..., :-1] + 1e-10], dim=-1), dim=-1)
    return trans * alpha


def render_depth(weights: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Expected termination distance (...,) = sum w t."""
    return (weights * t).sum(dim=-1)


def render_semantics(weights: torch.Tensor, logits: torch.Tensor) -> torch.Tensor:
    """Class distribution (..., C) = sum w softmax(logits)."""
    return (weights[..., None] * torch.softmax(logits, dim=-1)).sum(dim=-2)


def render_colour(weights: torch.Tensor, colours: torch.Tensor) -> torch.Tensor:
    """Colour per render view (..., V, 3) from per-point colours (..., S, V, 3)."""
    return (weights[..., None, None] * colours).sum(dim=-3)



def sample_view_colours(points: torch.Tensor, images: torch.Tensor, K: torch.Tensor,
                        ref_to_cam: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Colours of reference-frame points (..., 3) seen by V views: images (V, 3, H, W), K (V, 3, 3), poses (V, 4, 4).

    Returns colours (..., V, 3) (bilinear, pixel-centre convention) and ``invalid`` (..., V): behind the
    view or outside its image.
    """
    V, _, H, W = images.shape
    flat = points.reshape(1, -1, 3)
    cam = flat @ ref_to_cam[:, :3, :3].transpose(1, 2) + ref_to_cam[:, None, :3, 3]      # (V, N, 3)
    z = cam[..., 2]
    pix = cam @ K.transpose(1, 2)
    uv = pix[..., :2] / z.clamp(min=1e-3)[..., None]
    scale = torch.tensor([2.0 / W, 2.0 / H], dtype=uv.dtype)
    grid = (uv + 0.5) * scale - 1.0
    invalid = (z <= 1e-3) | (grid.abs() > 1).any(dim=-1)
    colours = F.grid_sample(images, grid[:, :, None, :].to(images.dtype), mode="bilinear",
                            padding_mode="border", align_corners=False)[..., 0]              # (V, 3, N)
    shape = points.shape[:-1]
    return colours.permute(2, 0, 1).reshape(*shape, V, 3), invalid.transpose(0, 1).reshape(*shape, V)


@dataclass
class RenderedRays:
    """Field samples and renderings along rays (R rays, S samples)."""

    t: torch.Tensor          # (R, S) distances
    weights: torch.Tensor    # (R, S)
    field: FieldOutput       # per-sample sigma / logits / invalid, leading shape (1, R, S)
    points: torch.Tensor     # (R, S, 3) reference frame

    @property
    def depth(self) -> torch.Tensor:
        return render_depth(self.weights, self.t)

    @property
    def semantics(self) -> torch.Tensor:
        return render_semantics(self.weights, self.field.logits[0])


def render_field(model: OccupancyNet, state: FieldState, origins: torch.Tensor, dirs: torch.Tensor,
                 num_samples: int = 64, jitter: bool = False, generator: torch.Generator | None = None) -> RenderedRays:
    """Query the field along rays (R, 3) between the model's z_near and z_far and composite the weights."""
    t = lindisp_samples(model.cfg.z_near, model.cfg.z_far, num_samples, (origins.shape[0],), jitter, generator)
    points = origins[:, None, :] + t[..., None] * dirs[:, None, :]
    field = model.query(state, points[None])
    return RenderedRays(t, ray_weights(field.sigma[0], t), field, points)


__all__ = ["lindisp_samples", "ray_weights", "render_depth", "render_semantics", "render_colour",
           "sample_view_colours", "RenderedRays", "render_field"]
