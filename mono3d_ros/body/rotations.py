"""Axis-angle -> rotation matrix with few autograd nodes (the body forward pass runs it on every optimiser step).

Same values as ``roma.rotvec_to_rotmat`` (Rodrigues; to float rounding), written as
``R = cos(t) I + sinc(t) [r]x + (1 - cos(t)) / t^2 r r^T`` on the unnormalised vector r (t = |r|): about a third of
roma's tensor operations, which on a (B, 20, 3) input are what the time goes to.  Below ``small`` the two
coefficients switch to their Taylor series, so values and gradients stay finite at r = 0.
"""
from __future__ import annotations

import torch

_SKEW = torch.tensor([  # [r]x = sum_a r_a _SKEW[a]
    [[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
    [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],
    [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
])


def rotvec_to_rotmat(rotvec: torch.Tensor, small: float = 1e-3) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) of axis-angle vectors (..., 3)."""
    t2 = rotvec.square().sum(-1, keepdim=True)[..., None]  # (..., 1, 1)
    is_small = t2 < small**2
    t2_safe = torch.where(is_small, torch.ones_like(t2), t2)
    t = t2_safe.sqrt()
    cos_t = torch.cos(t)
    cos = torch.where(is_small, 1.0 - 0.5 * t2, cos_t)
    sinc = torch.where(is_small, 1.0 - t2 / 6.0, torch.sin(t) / t)
    versine = torch.where(is_small, 0.5 - t2 / 24.0, (1.0 - cos_t) / t2_safe)
    skew = torch.einsum("...a,aij->...ij", rotvec, _SKEW.to(rotvec.dtype))
    eye = torch.eye(3, dtype=rotvec.dtype)
    return cos * eye + sinc * skew + versine * (rotvec[..., :, None] * rotvec[..., None, :])
