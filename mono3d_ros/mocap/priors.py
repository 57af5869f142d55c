"""Pose, bending and shape priors for fitting a :class:`~mono3d_ros.body.BodyModel` without VPoser.

Pose prior (what we can justify without a learned prior): a zero-mean diagonal Gaussian on the joint rotations,
one standard deviation per joint from the typical range of motion (hips/shoulders ~1 rad, spine segments 0.25 rad,
collars 0.15 rad), with elbows and knees treated as hinges: their flexion angle (rotation about the anatomical
flexion axis) is loose (1.2 rad), their off-axis rotation tight (0.15-0.2 rad), and the flexion angle has hard-ish
joint limits [-0.05, 2.6] rad (quadratic penalty outside); hips and spine have range limits on their flexion
component too (``COMPONENT_LIMITS``).  Flexion axes come from the model's rest skeleton:
elbows bend the forearm forwards (+z), knees bend the shin backwards (-z).  Bending prior (SMPLify, thesis eq. 5.1):
``sum exp(-flexion)`` over elbows and knees penalises hyper-extension.  Shape prior: L2 on ``betas``.
"""
from __future__ import annotations

import torch

from mono3d_ros.body import JOINTS, POSE_JOINTS, BodyModel

_BALL_SIGMA = {
    "left_hip": 0.9, "right_hip": 0.9, "left_ankle": 0.35, "right_ankle": 0.35,
    "spine1": 0.25, "spine2": 0.25, "spine3": 0.25, "neck": 0.35, "head": 0.35,
    "left_collar": 0.15, "right_collar": 0.15, "left_shoulder": 0.9, "right_shoulder": 0.9,
    "left_wrist": 0.5, "right_wrist": 0.5,
}
# hinge joint -> (distal joint, flexion moves the distal segment along this canonical direction, off-axis sigma)
_HINGES = {
    "left_elbow": ("left_wrist", (0.0, 0.0, 1.0), 0.2), "right_elbow": ("right_wrist", (0.0, 0.0, 1.0), 0.2),
    "left_knee": ("left_ankle", (0.0, 0.0, -1.0), 0.15), "right_knee": ("right_ankle", (0.0, 0.0, -1.0), 0.15),
}
FLEX_SIGMA = 1.2
FLEX_LIMITS = (-0.05, 2.6)
# Range limits on single axis-angle components (rad): hip extension (thigh backwards, +x) stops near 20 degrees,
# which removes the thigh's depth flip that keypoints alone cannot tell apart (a seated person's thighs pointing
# at the camera vs. backwards into the seat); the spine bends more forwards than backwards.
COMPONENT_LIMITS = {
    "left_hip": (0, -2.4, 0.35), "right_hip": (0, -2.4, 0.35),
    "spine1": (0, -0.8, 0.4), "spine2": (0, -0.8, 0.4), "spine3": (0, -0.8, 0.4),
}


def hinge_axes(body: BodyModel) -> torch.Tensor:
    """(4, 3) flexion axes of the hinges (elbows, knees) from the rest skeleton: a = d x m, d = segment direction."""
    with torch.no_grad():
        rest = dict(zip(JOINTS, body(body.zero_params()).joints[0]))
    axes = []
    for joint, (distal, motion, _) in _HINGES.items():
        d = torch.nn.functional.normalize(rest[distal] - rest[joint], dim=0)
        axes.append(torch.nn.functional.normalize(torch.linalg.cross(d, torch.tensor(motion)), dim=0))
    return torch.stack(axes)


class PosePrior(torch.nn.Module):
    """Energy per body (B,) of ``body_pose`` (B, 19, 3); :meth:`flexion` gives the hinge angles (B, 4)."""

    def __init__(self, body: BodyModel) -> None:
        super().__init__()
        self.register_buffer("axes", hinge_axes(body))
        self.hinge_ids = [POSE_JOINTS.index(j) for j in _HINGES]
        self.ball_ids = [POSE_JOINTS.index(j) for j in _BALL_SIGMA]
        self.register_buffer("ball_sigma", torch.tensor([_BALL_SIGMA[j] for j in _BALL_SIGMA]))
        self.register_buffer("off_sigma", torch.tensor([h[2] for h in _HINGES.values()]))
        self.limit_joints = [POSE_JOINTS.index(j) for j in COMPONENT_LIMITS]
        self.limit_axes = [a for a, _, _ in COMPONENT_LIMITS.values()]
        self.register_buffer("limit_lo", torch.tensor([lo for _, lo, _ in COMPONENT_LIMITS.values()]))
        self.register_buffer("limit_hi", torch.tensor([hi for _, _, hi in COMPONENT_LIMITS.values()]))

    def flexion(self, body_pose: torch.Tensor) -> torch.Tensor:
        return (body_pose[:, self.hinge_ids] * self.axes).sum(-1)

    def forward(self, body_pose: torch.Tensor) -> torch.Tensor:
        ball = (body_pose[:, self.ball_ids].square().sum(-1) / self.ball_sigma.square()).sum(-1)
        hinge = body_pose[:, self.hinge_ids]
        flex = (hinge * self.axes).sum(-1)
        off = hinge - flex[..., None] * self.axes
        lo, hi = FLEX_LIMITS
        limits = torch.relu(lo - flex).square() + torch.relu(flex - hi).square()
        hinge_energy = flex.square() / FLEX_SIGMA**2 + off.square().sum(-1) / self.off_sigma.square() + 100.0 * limits
        angle = body_pose[:, self.limit_joints, self.limit_axes]
        ranges = torch.relu(self.limit_lo - angle).square() + torch.relu(angle - self.limit_hi).square()
        return ball + hinge_energy.sum(-1) + 100.0 * ranges.sum(-1)

    def bending(self, body_pose: torch.Tensor) -> torch.Tensor:
        """SMPLify's bending prior (B,): sum of exp(-flexion) over elbows and knees."""
        return torch.exp(-self.flexion(body_pose)).sum(-1)


def shape_prior(betas: torch.Tensor) -> torch.Tensor:
    """(B,) squared norm of the shape coefficients."""
    return betas.square().sum(-1)
