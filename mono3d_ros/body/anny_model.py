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
import torch

from mono3d_ros.body.base import JOINTS, LANDMARKS, POSE_JOINTS, BodyModel, BodyOutput, BodyParams
from mono3d_ros.body.base import vertex_normals
from mono3d_ros.body.parts import segment_parts
from mono3d_ros.body.rotations import rotvec_to_rotmat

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


def _jump_tables(parent: list[int]) -> list[list[int]]:
    """Ancestor tables for pointer jumping over the joint tree, with a sentinel joint ``len(parent)`` above the
    root: table i maps each joint to its ancestor 2^i levels up (or the sentinel), as many tables as the depth
    needs."""
    n = len(parent)
    up = [p if p >= 0 else n for p in parent] + [n]
    depth = [0] * n
    for k in range(1, n):
        depth[k] = depth[parent[k]] + 1
    tables = []
    while 2 ** len(tables) <= max(depth):
        tables.append(up)
        up = [up[j] for j in up]
    return tables


class AnnyBody(BodyModel):
    """anny behind :class:`BodyModel` (float32).  anny's shape-dependent part (blendshapes, bone orientations: most
    of its cost) is evaluated once per ``betas`` value that needs no gradient; ``vertex_ids`` skins only those.

    The pose part runs on every optimiser step, where the cost is the number of small tensor operations, not
    their size: all 20 rotations in one call, the chain of joint rotations by pointer jumping (3 batched products
    instead of one per joint), the translations of all joints as one product with the ancestor matrix, and the
    global rotation and the pelvis placement folded into the 20 joint transforms."""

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
        # Landmark weights below 1e-4 dropped (renormalised): 1162 instead of 8795 support vertices, <= 0.2 mm change.
        weights = regressor.regression_weights.to(torch.float32)
        weights = torch.where(weights >= 1e-4, weights, torch.zeros_like(weights))
        support = torch.nonzero(weights.sum(0) > 0)[:, 0]
        self.register_buffer("landmark_ids", support)
        self.register_buffer("landmark_weights", weights[:, support] / weights[:, support].sum(1, keepdim=True))
        self.register_buffer("all_ids", torch.arange(weights.shape[1]))
        joint_of = {labels.index(ANNY_BONES[j]): i for i, j in enumerate(JOINTS)}

        def driving_joint(bone: int) -> int:  # nearest posed ancestor-or-self
            while bone not in joint_of:
                bone = self.model.bone_parents[bone]
            return joint_of[bone]

        self.register_buffer("joint_of_bone", torch.tensor([driving_joint(b) for b in range(len(labels))]))
        self.joint_parent = [-1] + [driving_joint(self.model.bone_parents[labels.index(ANNY_BONES[j])])
                                    for j in JOINTS[1:]]
        assert all(p < k for k, p in enumerate(self.joint_parent)), "JOINTS must list parents first"
        self.register_buffer("jumps", torch.tensor(_jump_tables(self.joint_parent)))
        self.register_buffer("parent_or_sentinel", self.jumps[0, : len(JOINTS)].clone())
        ancestors = torch.eye(len(JOINTS))  # [k, j] = 1 when joint j is k or one of its ancestors
        for k in range(1, len(JOINTS)):
            ancestors[k] += ancestors[self.joint_parent[k]]
        self.register_buffer("ancestors", ancestors)
        self._rows_cache: tuple | None = None
        self._cache_key, self._cache = None, None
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

    def _reference(self, betas: torch.Tensor, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The body at identity pose deltas, collapsed onto our 20 joints (cached while ``betas`` is constant).

        Blend rows: per vertex and joint k, the homogeneous point P_vk = sum over the bones c driven by k of
        w_c [T0_c v; 1] (T0_c: anny's skinning transform at identity deltas), flattened to (B, N, 20 * 4).  Posing
        joint k by R_k about its head q_k composes the affine S_k = S_parent o Rot(R_k, q_k); by linearity of blend
        skinning a posed vertex is sum_k S_k P_vk (exact, 20 transforms instead of 104, one matrix product).
        Returns the rows of ``ids`` (B, N, 80), the landmark rows (B, 23, 80) and the heads q (B, 20, 3).
        With a gradient on ``betas`` only the rows needed are built and nothing is cached.
        """
        key = None if betas.requires_grad else (tuple(betas.shape), betas.detach().numpy().tobytes())
        if key is None or key != self._cache_key:
            B = betas.shape[0]
            out = self.model(torch.eye(4).repeat(B, self.model.bone_count, 1, 1),
                             phenotype_kwargs=0.5 + betas.to(torch.float32).clamp(-0.5, 0.5))
            W, P = out["bone_poses"], out["rest_bone_poses"].expand(B, -1, -1, -1)
            T0 = W @ torch.linalg.inv(P)  # (B, bones, 4, 4)
            subset = self.all_ids if key is not None else torch.cat([ids, self.landmark_ids])
            V, J = len(subset), len(JOINTS)
            rest = torch.cat([out["rest_vertices"].expand(B, -1, -1)[:, subset], torch.ones(B, V, 1)], -1)
            blend = torch.zeros(B, V * J, 4)
            bones = self.model.vertex_bone_indices[subset].long()
            weights = self.model.vertex_bone_weights[subset].to(torch.float32)
            for k in range(bones.shape[1]):
                moved = (T0[:, bones[:, k]] @ rest[..., None])[..., 0] * weights[None, :, k, None]
                blend = blend.index_add(1, torch.arange(V) * J + self.joint_of_bone[bones[:, k]], moved)
            blend = blend.reshape(B, V, J * 4)
            heads = W[:, self.joint_bones, :3, 3]
            if key is None:
                n = len(ids)
                return blend[:, :n], self.landmark_weights @ blend[:, n:], heads
            landmarks = self.landmark_weights @ blend[:, self.landmark_ids]
            self._cache_key, self._cache = key, (blend, landmarks, heads)
        blend, landmarks, heads = self._cache
        return (blend if ids is self.all_ids else self._rows(blend, ids)), landmarks, heads

    def _rows(self, blend: torch.Tensor, ids: torch.Tensor) -> torch.Tensor:
        """``blend[:, ids]``, kept while ``blend`` and ``ids`` repeat (an optimiser's steps ask for the same rows)."""
        last = self._rows_cache
        if last is not None and last[0] is blend and last[1].shape == ids.shape and torch.equal(last[1], ids):
            return last[2]
        rows = blend[:, ids]
        self._rows_cache = (blend, ids.clone(), rows)
        return rows

    def forward(self, params: BodyParams, vertex_ids: torch.Tensor | None = None) -> BodyOutput:
        B, J, C = params.batch_size, len(JOINTS), self.C
        ids = self.all_ids if vertex_ids is None else torch.as_tensor(vertex_ids, dtype=torch.int64)
        vertex_rows, landmark_rows, heads = self._reference(params.betas, ids)
        # C^T R(r) C = R(C^T r): the pose in anny's axes ('local-ref'); the global orientation in the same call
        R = rotvec_to_rotmat(torch.cat([params.global_orient[:, None], params.body_pose @ C], 1).to(torch.float32))
        eye = torch.eye(3).expand(B, 1, 3, 3)
        A = torch.cat([eye, R[:, 1:], eye], 1)  # local rotations: root (identity), posed joints, sentinel
        for jump in self.jumps:  # afterwards A_k = product of the local rotations from the root down to k
            A = A[:, jump] @ A
        # posing k by R_k about its head q_k: S_k x = A_k x + t_k, t_k = t_parent + (A_parent - A_k) q_k
        q = heads[..., None]
        Aq = (A[:, :J] @ q)[..., 0]
        t = self.ancestors @ ((A[:, self.parent_or_sentinel] @ q)[..., 0] - Aq)
        G = (R[:, 0] @ C).transpose(1, 2)  # (row vectors) anny frame -> canonical -> global rotation
        joints = (Aq + t) @ G
        offset = (params.transl - joints[:, 0])[:, None]  # the pelvis to transl
        S = torch.cat([A[:, :J], t[..., None]], -1).transpose(-1, -2).reshape(B, -1, 3) @ G  # (B, 80, 3)
        return BodyOutput(vertices=lambda: vertex_rows @ S + offset, joints=joints + offset,
                          landmarks=landmark_rows @ S + offset)
