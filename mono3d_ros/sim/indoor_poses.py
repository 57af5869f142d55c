"""Body pose library of the indoor motions, as joint axis-angles in the canonical body frame.

Canonical frame of :mod:`mono3d_ros.body.base`: y up, body facing +z, x to its left.  Signs used here:
a hip or shoulder flexes forward with a negative rotation about x, a knee flexes with a positive one, the
trunk bends forward with a positive one; an arm comes down from anny's A-pose towards the body with a
rotation about z (negative on the left, positive on the right).
"""
from __future__ import annotations

import numpy as np

from mono3d_ros.body import POSE_JOINTS

Pose = np.ndarray  # (len(POSE_JOINTS), 3) axis-angles
_INDEX = {name: i for i, name in enumerate(POSE_JOINTS)}


def make_pose(**rotations: tuple[float, float, float]) -> Pose:
    """A pose with the named joints rotated (axis-angle, canonical axes) and all others at rest."""
    pose = np.zeros((len(POSE_JOINTS), 3))
    for name, rotvec in rotations.items():
        pose[_INDEX[name]] = rotvec
    return pose


def blend(a: Pose, b: Pose, w: float) -> Pose:
    """Linear blend of axis-angles (adequate for the moderate, mostly single-axis rotations used here)."""
    return (1.0 - w) * a + w * b


ARMS_DOWN = dict(left_shoulder=(0.2, 0.0, -0.6), right_shoulder=(0.2, 0.0, 0.6),
                 left_elbow=(-0.1, 0.0, 0.0), right_elbow=(-0.1, 0.0, 0.0))


def stand() -> Pose:
    return make_pose(**ARMS_DOWN)


def walk(phase: float, stride: float = 1.0) -> Pose:
    """Walking cycle at ``phase`` (radians); ``stride`` scales the swing amplitudes."""
    s, c = np.sin(phase), np.cos(phase)
    hip = 0.4 * stride
    return make_pose(
        left_hip=(-hip * s, 0, 0), right_hip=(hip * s, 0, 0),
        left_knee=(0.15 + 0.55 * stride * max(0.0, -c), 0, 0), right_knee=(0.15 + 0.55 * stride * max(0.0, c), 0, 0),
        left_ankle=(0.1 * s, 0, 0), right_ankle=(-0.1 * s, 0, 0),
        left_shoulder=(0.35 * stride * s, 0, -0.6), right_shoulder=(-0.35 * stride * s, 0, 0.6),
        left_elbow=(-0.3, 0, 0), right_elbow=(-0.3, 0, 0), spine1=(0.05, 0.08 * s, 0),
    )


def crouch(amount: float) -> Pose:
    """Standing up to half-sitting: ``amount`` 0 = upright, 1 = thighs at about 70 degrees, trunk forward."""
    return make_pose(
        left_hip=(-1.2 * amount, 0, 0), right_hip=(-1.2 * amount, 0, 0),
        left_knee=(1.3 * amount, 0, 0), right_knee=(1.3 * amount, 0, 0),
        left_ankle=(-0.2 * amount, 0, 0), right_ankle=(-0.2 * amount, 0, 0),
        spine1=(0.35 * amount, 0, 0), spine2=(0.1 * amount, 0, 0),
        left_shoulder=(-0.5 * amount, 0, -0.6), right_shoulder=(-0.5 * amount, 0, 0.6),
        left_elbow=(-0.4 * amount, 0, 0), right_elbow=(-0.4 * amount, 0, 0),
    )


def seated(knee: float = 1.57, recline: float = 0.0) -> Pose:
    """Sitting: thighs horizontal, knees flexed by ``knee`` rad, trunk reclined by ``recline`` rad, hands on thighs."""
    return make_pose(
        left_hip=(-1.57, 0, 0.05), right_hip=(-1.57, 0, -0.05),
        left_knee=(knee, 0, 0), right_knee=(knee, 0, 0),
        left_ankle=(1.57 - knee - 0.1, 0, 0), right_ankle=(1.57 - knee - 0.1, 0, 0),
        spine1=(-recline, 0, 0), spine2=(0.05, 0, 0), head=(0.1, 0, 0),
        left_shoulder=(-0.3, 0, -0.8), right_shoulder=(-0.3, 0, 0.8),
        left_elbow=(-0.8, 0, 0), right_elbow=(-0.8, 0, 0),
    )


def lying(knee: float = 0.15) -> Pose:
    """Lying on the back, legs nearly straight, arms along the body."""
    return make_pose(
        left_hip=(-0.1, 0, 0.05), right_hip=(-0.1, 0, -0.05),
        left_knee=(knee, 0, 0), right_knee=(knee, 0, 0),
        left_ankle=(0.2, 0, 0), right_ankle=(0.2, 0, 0),
        left_shoulder=(0.3, 0, -0.7), right_shoulder=(0.3, 0, 0.7),
        left_elbow=(0.0, 0, 0), right_elbow=(0.0, 0, 0), head=(0.25, 0, 0),
    )


def leaning(amount: float) -> Pose:
    """Bending forward over a table with the arms reaching down to its top; ``amount`` in [0, 1]."""
    return make_pose(
        left_hip=(-0.6 * amount, 0, 0), right_hip=(-0.6 * amount, 0, 0),
        left_knee=(0.1 * amount, 0, 0), right_knee=(0.1 * amount, 0, 0),
        left_ankle=(0.2 * amount, 0, 0), right_ankle=(0.2 * amount, 0, 0),
        spine1=(0.35 * amount, 0, 0), spine2=(0.3 * amount, 0, 0), spine3=(0.1 * amount, 0, 0),
        head=(-0.5 * amount, 0, 0),
        left_shoulder=(0.2 - 0.9 * amount, 0, -0.6 + 0.3 * amount),
        right_shoulder=(0.2 - 0.9 * amount, 0, 0.6 - 0.3 * amount),
        left_elbow=(-0.1, 0, 0), right_elbow=(-0.1, 0, 0),
    )

