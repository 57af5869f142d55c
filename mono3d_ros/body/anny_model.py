"""The default body model: anny (NAVER, Apache-2.0 code, CC0 MakeHuman data, shipped in its wheel).

anny builds its model data once per machine (about a minute, more on a busy CPU) and caches it under
``$ANNY_CACHE_DIR`` (default ``~/.cache/anny``; later constructions load in about 2 s); within one process
:func:`mono3d_ros.body.load_body_model` keeps one instance.  anny's own frame is z up, -y forward, x left,
pelvis at the origin; this adapter maps it to the canonical frame of :mod:`mono3d_ros.body.base`.

Shape (``betas``, 6): anny's phenotypes gender, age, muscle, weight, height, proportions, each as an offset from
the neutral 0.5 (phenotypes live in [0, 1]; ``betas`` are clamped to [-0.5, 0.5]).  ``age`` offsets below about
-0.2 give children; the fitters' L2 shape prior keeps adults adult.
"""
from __future__ import annotations

import numpy as np
import roma
import torch

from mono3d_ros.body.base import JOINTS, LANDMARKS, POSE_JOINTS, BodyModel, BodyOutput, BodyParams, place
from mono3d_ros.body.base import vertex_normals
from mono3d_ros.body.parts import segment_parts

# Our joint name -> anny bone label.  anny's twist bones (upperleg02, lowerarm02, ...) and the second and third
# neck bones stay at rest; spine1..3 are its lumbar, lower-thoracic and upper-thoracic bones.
ANNY_BONES: dict[str, str] = {
    "pelvis": "root",
    "left_hip": "upperleg01.L", "right_hip": "upperleg01.R",
    "left_knee": "lowerleg01.L", "right_knee": "lowerleg01.R",
    "left_ankle": "foot.L", "right_ankle": "foot.R",
    "spine1": "spine04", "spine2": "spine02", "spine3": "spine01",
    "neck": "neck01", "head": "head",
    "left_collar": "clavicle.L", "right_collar": "clavicle.R",
    "left_shoulder": "upperarm01.L", "right_shoulder": "upperarm01.R",
    "left_elbow": "lowerarm01.L", "right_elbow": "lowerarm01.R",
    "left_wrist": "wrist.L", "right_wrist": "wrist.R",
}

# anny frame -> canonical frame (x, y, z) -> (x, z, -y): a proper rotation.
_ANNY_TO_CANONICAL = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

# Dominant-bone name prefix -> limb part (".L"/".R" picks the side); torso bones are split by segment_parts.
_LIMB_PREFIXES: tuple[tuple[str, str], ...] = (
    ("neck", "head"), ("head", "head"), ("eye", "head"),
    ("wrist", "hand"), ("finger", "hand"), ("metacarpal", "hand"),
    ("lowerarm", "forearm"), ("upperarm", "upper_arm"), ("shoulder", "upper_arm"),
    ("upperleg", "thigh"), ("lowerleg", "leg"), ("foot", "foot"), ("toe", "foot"),
)


def _part_of_bone(label: str) -> str | None:
    side = "left_" if label.endswith(".L") else "right_" if label.endswith(".R") else ""
    for prefix, part in _LIMB_PREFIXES:
        if label.startswith(prefix):
            return part if part == "head" else side + part
    return None  # root, pelvis, spine, clavicle: torso family


class AnnyBody(BodyModel):
    """anny behind :class:`BodyModel` (float32, linear blend skinning through anny's own kernels)."""

    num_betas = 6

    def __init__(self) -> None:
        super().__init__()
        import anny

        self.model = anny.Anny().to(torch.float32)
        self.model.requires_grad_(False)
        labels = list(self.model.bone_labels)
        self.register_buffer("pose_bones", torch.tensor([labels.index(ANNY_BONES[j]) for j in POSE_JOINTS]))
        self.register_buffer("joint_bones", torch.tensor([labels.index(ANNY_BONES[j]) for j in JOINTS]))
        self.register_buffer("C", _ANNY_TO_CANONICAL.clone())
        regressor = anny.KeypointsRegressor.coco(self.model, labels=list(LANDMARKS))
        self.register_buffer("landmark_weights", regressor.regression_weights.to(torch.float32))
        self.register_buffer("faces", self.model.faces.to(torch.int64))
        self.phenotype_labels = list(self.model.phenotype_labels)
        self.part_ids = self._segment(labels)

    def _segment(self, labels: list[str]) -> np.ndarray:
        with torch.no_grad():
            rest = self.forward(self.zero_params())
            normals = vertex_normals(rest.vertices, self.faces)[0].numpy()
        weights = self.model.vertex_bone_weights.numpy()
        indices = self.model.vertex_bone_indices.numpy()
        dominant = indices[np.arange(len(indices)), weights.argmax(1)]
        joints = dict(zip(JOINTS, rest.joints[0].numpy()))
        hip_height = 0.5 * (joints["left_hip"][1] + joints["right_hip"][1])
        shoulder_height = 0.5 * (joints["left_shoulder"][1] + joints["right_shoulder"][1])
        return segment_parts(rest.vertices[0].numpy(), normals, [_part_of_bone(labels[b]) for b in dominant],
                             float(hip_height), float(shoulder_height))

    def forward(self, params: BodyParams) -> BodyOutput:
        B = params.batch_size
        C = self.C
        local = roma.rotvec_to_rotmat(params.body_pose.to(torch.float32))  # canonical axes
        local = C.T @ local @ C  # anny's world-aligned axes ('local-ref' parameterisation)
        deltas = torch.eye(4).repeat(B, self.model.bone_count, 1, 1)
        deltas[:, self.pose_bones, :3, :3] = local
        phenotypes = 0.5 + params.betas.to(torch.float32).clamp(-0.5, 0.5)
        out = self.model(deltas, phenotype_kwargs=phenotypes)
        vertices = out["vertices"] @ C.T
        joints = out["bone_poses"][:, self.joint_bones, :3, 3] @ C.T
        landmarks = torch.einsum("kv,bvd->bkd", self.landmark_weights, vertices)
        pelvis = joints[:, 0]
        return BodyOutput(vertices=place(vertices, pelvis, params), joints=place(joints, pelvis, params),
                          landmarks=place(landmarks, pelvis, params))
