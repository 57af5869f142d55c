"""Pose, bending and shape priors for fitting a :class:`~mono3d_ros.body.BodyModel` without VPoser.

Pose prior (what we can justify without a learned prior): a zero-mean diagonal Gaussian on the joint rotations,
one standard deviation per joint from the typical range of motion (hips/shoulders ~1 rad, spine segments 0.25 rad,
collars 0.15 rad), with elbows and knees treated as hinges: their flexion angle (rotation about the anatomical
flexion axis) is loose (1.2 rad), their off-axis rotation tight for knees (0.15 rad) and looser for elbows
(0.6 rad: anny's arms rest in an A-pose, so the skeleton's elbow hinge is diagonal, while a forearm raised about
the body's x axis, as the simulator and many people hold a relaxed arm, is half off that axis), and the flexion angle has hard-ish
joint limits [-0.05, 2.6] rad (quadratic penalty outside); hips and spine have range limits on their flexion
component too (``COMPONENT_LIMITS``).  Flexion axes come from the model's rest skeleton:
elbows bend the forearm forwards (+z), knees bend the shin backwards (-z).  Bending prior (SMPLify, thesis eq. 5.1),
one-sided: ``sum exp(max(-flexion, 0)) - 1`` over elbows and knees penalises hyper-extension only.  Shape prior: L2 on ``betas``.

Modes: a single zero-mean Gaussian makes sitting expensive (a seated pose, hips and knees at 90 degrees, costs
~10 units against ~1 for standing), so stage 1 explains a seated person seen from above by a less bent body
farther away (0.5-1 m depth errors on the benchmark).  As SMPLify's mixture prior, the energy is the minimum over
modes (``MODES``: standing at rest, seated with hips flexed and knees bent ``SEATED_ANGLE``) of the Gaussian part
around each mode's mean; the joint limits apply to the absolute angles.  Lying is the standing mode with another
global orientation, which the prior does not see.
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
    "left_elbow": ("left_wrist", (0.0, 0.0, 1.0), 0.6), "right_elbow": ("right_wrist", (0.0, 0.0, 1.0), 0.6),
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


SEATED_ANGLE = 1.5  # rad, hip flexion and knee bend of the seated mode
MODES: tuple[str, ...] = ("standing", "seated")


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
        self.register_buffer("means", torch.stack([self.mode_pose(m) for m in MODES]))

    def mode_pose(self, mode: str) -> torch.Tensor:
        """Mean body pose (19, 3) of a mode of :data:`MODES`."""
        pose = torch.zeros(len(POSE_JOINTS), 3)
        if mode == "seated":
            for side, axis in (("left", 2), ("right", 3)):
                pose[POSE_JOINTS.index(f"{side}_hip"), 0] = -SEATED_ANGLE  # hip flexion: negative x rotation
                pose[POSE_JOINTS.index(f"{side}_knee")] = SEATED_ANGLE * self.axes[axis]
        elif mode != "standing":
            raise ValueError(f"unknown pose mode {mode!r}; expected one of {MODES}")
        return pose

    def flexion(self, body_pose: torch.Tensor) -> torch.Tensor:
        return (body_pose[:, self.hinge_ids] * self.axes).sum(-1)

    def gaussian(self, body_pose: torch.Tensor) -> torch.Tensor:
        """(B,) the Gaussian part of the energy of ``body_pose`` taken as a deviation from a mode mean."""
        ball = (body_pose[:, self.ball_ids].square().sum(-1) / self.ball_sigma.square()).sum(-1)
        hinge = body_pose[:, self.hinge_ids]
        flex = (hinge * self.axes).sum(-1)
        off = hinge - flex[..., None] * self.axes
        return ball + (flex.square() / FLEX_SIGMA**2 + off.square().sum(-1) / self.off_sigma.square()).sum(-1)

    def limits(self, body_pose: torch.Tensor) -> torch.Tensor:
        """(B,) quadratic penalties outside the hinge and component ranges (absolute angles)."""
        lo, hi = FLEX_LIMITS
        flex = self.flexion(body_pose)
        hinge = (torch.relu(lo - flex).square() + torch.relu(flex - hi).square()).sum(-1)
        angle = body_pose[:, self.limit_joints, self.limit_axes]
        ranges = torch.relu(self.limit_lo - angle).square() + torch.relu(angle - self.limit_hi).square()
        return 100.0 * (hinge + ranges.sum(-1))

    def mode_energies(self, body_pose: torch.Tensor) -> torch.Tensor:
        """(B, len(MODES)) Gaussian energy around each mode."""
        return torch.stack([self.gaussian(body_pose - mean) for mean in self.means], -1)

    def forward(self, body_pose: torch.Tensor) -> torch.Tensor:
        return self.mode_energies(body_pose).min(-1).values + self.limits(body_pose)

    def bending(self, body_pose: torch.Tensor) -> torch.Tensor:
        """SMPLify's bending prior (B,) made one-sided: sum of exp(max(-flexion, 0)) - 1 over elbows and knees.
        SMPLify's exp(-flexion) also rewards every bent knee (1 - exp(-1.5) ~ 0.8 units each), which with the
        seated mode tips standing people into seated fits; only hyper-extension is penalised here."""
        return (torch.exp(torch.relu(-self.flexion(body_pose))) - 1.0).sum(-1)


def shape_prior(betas: torch.Tensor) -> torch.Tensor:
    """(B,) squared norm of the shape coefficients."""
    return betas.square().sum(-1)
