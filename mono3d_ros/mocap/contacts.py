"""Body contacts: which body vertices touch the scene (in place of POSA, behind a replaceable interface).

:class:`PartPriorContacts` starts from the body parts PROX uses for contact (legs and feet, hands, gluteus, back,
thighs) and sharpens them with the pose and, when given, with the distance to the scene:

- feet soles (foot vertices facing down) always;
- gluteus and the undersides of the thighs only when sitting (mean hip flexion above ``sit_flexion``) or lying;
- back only when lying or reclining (torso axis tilted more than ``recline_deg`` from the scene's up);
- any candidate must face the support it would rest on: its normal points against ``up`` (n . up < -0.2) for
  seat/floor contacts, or backwards for the back (n . torso_front < -0.3);
- hands only near the scene (they are not in the pose-only prior).
With scene distances, a candidate's probability decays as exp(-(d / proximity_m)^2) beyond ``near_m``.
Probabilities >= 0.5 are contacts (POSA's threshold).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from mono3d_ros.body import JOINTS, POSE_JOINTS, BodyModel, BodyOutput, BodyParams


class ContactEstimator(Protocol):
    def __call__(self, body: BodyModel, params: BodyParams, out: BodyOutput, up: np.ndarray,
                 scene_distance: np.ndarray | None = None) -> np.ndarray:
        """Contact probability (V,) per body vertex of the first body of ``out`` (all vertices, camera frame)."""


@dataclass
class PartPriorContacts:
    sit_flexion: float = 0.7  # rad, mean hip flexion (SMPL-like x rotation) above which the person sits
    recline_deg: float = 30.0
    lie_deg: float = 60.0
    near_m: float = 0.05
    proximity_m: float = 0.10

    def __call__(self, body: BodyModel, params: BodyParams, out: BodyOutput, up: np.ndarray,
                 scene_distance: np.ndarray | None = None) -> np.ndarray:
        up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
        with torch.no_grad():
            normals = body.vertex_normals(out.vertices[:1])[0].numpy().astype(np.float64)
        joints = dict(zip(JOINTS, out.joints[0].detach().numpy().astype(np.float64)))
        torso = joints["neck"] - joints["pelvis"]
        tilt = np.degrees(np.arccos(np.clip(torso @ up / np.linalg.norm(torso), -1, 1)))
        hips = params.body_pose[0, [POSE_JOINTS.index("left_hip"), POSE_JOINTS.index("right_hip")], 0]
        sitting = float(-hips.mean()) > self.sit_flexion  # hip flexion is a negative x rotation
        lying = tilt > self.lie_deg
        facing_down = normals @ up < -0.2
        prob = np.zeros(body.num_vertices)
        prob[body.part_mask("left_foot", "right_foot") & facing_down] = 1.0
        if sitting or lying:
            prob[body.part_mask("gluteus") & facing_down] = 1.0
            prob[body.part_mask("left_thigh", "right_thigh") & facing_down] = 0.8
        if lying or tilt > self.recline_deg:
            # the back rests on what is behind it: normals opposing the body's front
            front = np.cross(joints["left_hip"] - joints["right_hip"], torso)
            front /= np.linalg.norm(front) + 1e-12
            back_facing = normals @ front < -0.3
            prob[body.part_mask("back") & back_facing] = 1.0
            if lying:
                prob[body.part_mask("left_leg", "right_leg", "head") & facing_down] = 0.8
        if scene_distance is not None:
            d = np.maximum(np.asarray(scene_distance) - self.near_m, 0.0)
            prob *= np.exp(-(d / self.proximity_m) ** 2)
            hands = body.part_mask("left_hand", "right_hand")
            prob[hands] = np.maximum(prob[hands], (np.asarray(scene_distance)[hands] < self.near_m) * 0.6)
        return prob


def contact_ids(prob: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    return np.flatnonzero(prob >= threshold)
