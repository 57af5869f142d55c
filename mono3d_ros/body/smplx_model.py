"""SMPL-X behind :class:`BodyModel`, for users who have the model files (``smplx`` is imported lazily).

Our 19 pose joints are the SMPL-X body joints of the same names; its ``left_foot``/``right_foot`` (toe) joints,
hands, jaw and eyes stay at rest.  Landmarks: nose, eyes, ears, toes and heels are the points the ``smplx``
package appends after its 55 skeleton joints; COCO shoulders, elbows, wrists, hips, knees and ankles are the
SMPL-X joints of those names.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from mono3d_ros.body.base import JOINTS, LANDMARKS, POSE_JOINTS, BodyModel, BodyOutput, BodyParams, place
from mono3d_ros.body.base import vertex_normals
from mono3d_ros.body.parts import segment_parts
from mono3d_ros.errors import UserError

# SMPL-X skeleton joints 0..21 (then jaw, eyes, 15 left-hand and 15 right-hand joints), then smplx's extra points.
SMPLX_BODY_JOINTS: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle", "right_ankle",
    "spine3", "left_foot", "right_foot", "neck", "left_collar", "right_collar", "head", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
)
_SMPLX_EXTRA = {
    "nose": 55, "right_eye": 56, "left_eye": 57, "right_ear": 58, "left_ear": 59, "left_big_toe": 60,
    "left_small_toe": 61, "left_heel": 62, "right_big_toe": 63, "right_small_toe": 64, "right_heel": 65,
}
_LEFT_HAND, _RIGHT_HAND = range(25, 40), range(40, 55)

_LIMB_PART = {
    "head": "head", "neck": "head",
    "left_shoulder": "left_upper_arm", "right_shoulder": "right_upper_arm",
    "left_elbow": "left_forearm", "right_elbow": "right_forearm",
    "left_wrist": "left_hand", "right_wrist": "right_hand",
    "left_hip": "left_thigh", "right_hip": "right_thigh", "left_knee": "left_leg", "right_knee": "right_leg",
    "left_ankle": "left_foot", "right_ankle": "right_foot", "left_foot": "left_foot", "right_foot": "right_foot",
}


def _limb_part(joint_index: int) -> str | None:
    """Part of the vertices dominated by SMPL-X skeleton joint ``joint_index`` (None: torso family)."""
    if joint_index in _LEFT_HAND:
        return "left_hand"
    if joint_index in _RIGHT_HAND:
        return "right_hand"
    if joint_index >= len(SMPLX_BODY_JOINTS):  # jaw, eyes
        return "head"
    return _LIMB_PART.get(SMPLX_BODY_JOINTS[joint_index])


class SmplxBody(BodyModel):
    """SMPL-X from ``model_path`` (a folder holding ``smplx/SMPLX_<GENDER>.npz`` or the model file itself)."""

    def __init__(self, model_path: str | Path, gender: str = "neutral", num_betas: int = 10) -> None:
        super().__init__()
        try:
            import smplx
        except ImportError as exc:
            raise UserError("the SMPL-X body model needs the 'smplx' package (pip install smplx)") from exc
        path = Path(model_path)
        if not path.exists():
            raise UserError(f"SMPL-X model path {path} does not exist")
        self.model = smplx.create(str(path), model_type="smplx", gender=gender, num_betas=num_betas,
                                  use_pca=False, flat_hand_mean=True)
        self.model.requires_grad_(False)
        self.num_betas = num_betas
        self.register_buffer("faces", torch.as_tensor(np.asarray(self.model.faces, dtype=np.int64)))
        self.pose_slots = [SMPLX_BODY_JOINTS.index(j) - 1 for j in POSE_JOINTS]
        self.joint_ids = [SMPLX_BODY_JOINTS.index(j) for j in JOINTS]
        self.landmark_ids = [_SMPLX_EXTRA[n] if n in _SMPLX_EXTRA else SMPLX_BODY_JOINTS.index(n) for n in LANDMARKS]
        self.part_ids = self._segment()

    def _segment(self) -> np.ndarray:
        dominant = self.model.lbs_weights.detach().numpy().argmax(1)
        with torch.no_grad():
            rest = self.forward(self.zero_params())
            normals = vertex_normals(rest.vertices, self.faces)[0].numpy()
        joints = dict(zip(JOINTS, rest.joints[0].numpy()))
        hips = 0.5 * (joints["left_hip"][1] + joints["right_hip"][1])
        shoulders = 0.5 * (joints["left_shoulder"][1] + joints["right_shoulder"][1])
        return segment_parts(rest.vertices[0].numpy(), normals, [_limb_part(int(d)) for d in dominant],
                             float(hips), float(shoulders))

    def forward(self, params: BodyParams, vertex_ids: torch.Tensor | None = None) -> BodyOutput:
        B = params.batch_size
        zeros = params.body_pose.new_zeros
        body_pose = zeros(B, len(SMPLX_BODY_JOINTS) - 1, 3)
        body_pose[:, self.pose_slots] = params.body_pose
        out = self.model(betas=params.betas, body_pose=body_pose.reshape(B, -1), global_orient=zeros(B, 3),
                         transl=zeros(B, 3))
        pelvis = out.joints[:, 0]
        vertices = out.vertices if vertex_ids is None else out.vertices[:, vertex_ids]
        vertices, joints, landmarks = place(pelvis, params, vertices, out.joints[:, self.joint_ids],
                                            out.joints[:, self.landmark_ids])
        return BodyOutput(vertices=vertices, joints=joints, landmarks=landmarks)
