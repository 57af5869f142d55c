"""The body-model interface shared by the MoCap stages and the indoor simulator.

Conventions (identical for every implementation, so fitters, priors and simulators need not know the model):

- Canonical body frame (rest, no global rotation): SMPL-like, y up, z forward (the body faces +z), x towards the
  body's left; metres.
- ``global_orient`` (B, 3) is an axis-angle rotation about the pelvis; ``transl`` (B, 3) is the posed *pelvis
  position*: ``vertices = R(global_orient) (v_rest_posed - pelvis) + transl``.  (SMPL-X's own ``transl`` is an
  offset of a shape-dependent pelvis; ours is the pelvis itself, which is what root-depth initialisation gives.)
- ``body_pose`` (B, 19, 3): axis-angles of the joints in :data:`POSE_JOINTS`, each a rotation about the joint in
  the axes of the canonical frame at rest (the convention of SMPL's local rotations), so one prior serves every
  model.  Fingers, toes, jaw and eyes stay at rest.
- ``betas`` (B, num_betas): shape coefficients, 0 = the model's neutral shape (an L2 prior is meaningful).
- Landmarks (B, 23, 3) in :data:`LANDMARKS` order: COCO-17 followed by six foot points (toes, heels); BODY_25 is
  derived from them (:func:`body25_from_landmarks`).
"""
from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass, fields, replace

import numpy as np
import roma
import torch

from mono3d_ros.body.parts import PART_ID, PARTS
from msg_adapters.keypoint_layouts import BODY25, COCO17

POSE_JOINTS: tuple[str, ...] = (
    "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle", "right_ankle", "spine3",
    "neck", "left_collar", "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist",
)
# Skeleton joints returned by ``BodyOutput.joints``: the pelvis, then the posed joints.
JOINTS: tuple[str, ...] = ("pelvis",) + POSE_JOINTS
FOOT_LANDMARKS: tuple[str, ...] = (
    "left_big_toe", "right_big_toe", "left_small_toe", "right_small_toe", "left_heel", "right_heel",
)
LANDMARKS: tuple[str, ...] = COCO17 + FOOT_LANDMARKS



@dataclass
class BodyParams:
    """Parameters of a batch of B bodies (torch tensors; set ``requires_grad`` on the ones to optimise)."""

    global_orient: torch.Tensor  # (B, 3) axis-angle
    body_pose: torch.Tensor  # (B, len(POSE_JOINTS), 3) axis-angle
    betas: torch.Tensor  # (B, num_betas)
    transl: torch.Tensor  # (B, 3) pelvis position

    @property
    def batch_size(self) -> int:
        return int(self.transl.shape[0])

    def detach(self) -> "BodyParams":
        return BodyParams(*(getattr(self, f.name).detach().clone() for f in fields(self)))

    def select(self, index: int | slice) -> "BodyParams":
        """The bodies ``index`` of the batch (an int keeps a batch of one)."""
        index = slice(index, index + 1) if isinstance(index, int) else index
        return BodyParams(*(getattr(self, f.name)[index] for f in fields(self)))

    def replace(self, **changes: torch.Tensor) -> "BodyParams":
        return replace(self, **changes)


class BodyOutput:
    """Posed bodies: ``vertices`` (B, V, 3) (or the rows asked for), ``joints`` (B, len(JOINTS), 3), ``landmarks``
    (B, len(LANDMARKS), 3).  ``vertices`` may be given as a function, called when they are first read: a keypoint
    fit reads only the landmarks, and skinning all vertices was more than half of its forward and backward pass
    (measured 2.1 vs 0.9 ms)."""

    def __init__(self, vertices: torch.Tensor | Callable[[], torch.Tensor], joints: torch.Tensor,
                 landmarks: torch.Tensor) -> None:
        self._vertices, self.joints, self.landmarks = vertices, joints, landmarks

    @property
    def vertices(self) -> torch.Tensor:
        if callable(self._vertices):
            self._vertices = self._vertices()
        return self._vertices

    @property
    def coco17(self) -> torch.Tensor:
        """(B, 17, 3) COCO-17 keypoints."""
        return self.landmarks[:, : len(COCO17)]

    @property
    def body25(self) -> torch.Tensor:
        """(B, 25, 3) OpenPose BODY_25 keypoints."""
        return body25_from_landmarks(self.landmarks)

    def keypoints(self, layout: str) -> torch.Tensor:
        """Keypoints in the layout ``coco17`` or ``body25`` (names of ``msg_adapters.keypoint_layouts``)."""
        name = layout.lower()
        if name == "coco17":
            return self.coco17
        if name == "body25":
            return self.body25
        raise ValueError(f"unknown keypoint layout {layout!r}; expected 'coco17' or 'body25'")


_LANDMARK_ID = {name: i for i, name in enumerate(LANDMARKS)}


def body25_from_landmarks(landmarks: torch.Tensor) -> torch.Tensor:
    """BODY_25 (B, 25, 3) from landmarks (B, 23, 3): neck = mid-shoulders, mid_hip = mid-hips, the rest by name."""
    derived = {
        "neck": ("left_shoulder", "right_shoulder"),
        "mid_hip": ("left_hip", "right_hip"),
    }
    columns = []
    for name in BODY25:
        if name in derived:
            a, b = derived[name]
            columns.append(0.5 * (landmarks[:, _LANDMARK_ID[a]] + landmarks[:, _LANDMARK_ID[b]]))
        else:
            columns.append(landmarks[:, _LANDMARK_ID[name]])
    return torch.stack(columns, dim=1)


def vertex_normals(vertices: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """Unit area-weighted vertex normals (B, V, 3) of triangle meshes (B, V, 3) sharing faces (F, 3)."""
    B, V, _ = vertices.shape
    a, b, c = (vertices[:, faces[:, i]] for i in range(3))
    face_normals = torch.linalg.cross(b - a, c - a)  # length = 2 x area: area weighting for free
    # one index_add over (B V, 3) rows, corners in the order 0, 1, 2 (3x faster than three along dim 1, same sums)
    rows = (faces.T.reshape(1, -1) + V * torch.arange(B)[:, None]).reshape(-1)
    normals = vertices.new_zeros(B * V, 3).index_add(0, rows, face_normals.repeat(1, 3, 1).reshape(-1, 3))
    return torch.nn.functional.normalize(normals.reshape(B, V, 3), dim=-1, eps=1e-12)


class BodyModel(abc.ABC, torch.nn.Module):
    """A differentiable parametric body: parameters -> vertices, joints and landmarks in one frame.

    Implementations set ``faces`` (F, 3) long tensor, ``part_ids`` (V,) numpy int array into :data:`PARTS`,
    ``num_betas``, and implement :meth:`forward`.
    """

    faces: torch.Tensor
    part_ids: np.ndarray
    num_betas: int

    @abc.abstractmethod
    def forward(self, params: BodyParams, vertex_ids: torch.Tensor | None = None) -> BodyOutput:
        """Posed bodies of the batch, in the frame of ``transl`` (for the MoCap stages: the camera frame).

        ``vertex_ids`` (N,): return only those vertices (B, N, 3) (faster where only a subset is needed)."""

    @property
    def num_vertices(self) -> int:
        return int(self.part_ids.shape[0])

    def zero_params(self, batch_size: int = 1, dtype: torch.dtype = torch.float32) -> BodyParams:
        """Rest pose, neutral shape, pelvis at the origin."""
        return BodyParams(
            global_orient=torch.zeros(batch_size, 3, dtype=dtype),
            body_pose=torch.zeros(batch_size, len(POSE_JOINTS), 3, dtype=dtype),
            betas=torch.zeros(batch_size, self.num_betas, dtype=dtype),
            transl=torch.zeros(batch_size, 3, dtype=dtype),
        )

    def vertex_normals(self, vertices: torch.Tensor) -> torch.Tensor:
        return vertex_normals(vertices, self.faces)

    def part_mask(self, *parts: str) -> np.ndarray:
        """Boolean (V,) mask of the vertices in any of the named parts."""
        unknown = set(parts) - set(PARTS)
        if unknown:
            raise ValueError(f"unknown body parts {sorted(unknown)}; known: {PARTS}")
        return np.isin(self.part_ids, [PART_ID[p] for p in parts])


def place(pelvis: torch.Tensor, params: BodyParams, *points: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """Each set of canonical-frame points (B, N, 3) rotated about the pelvis (B, 3) by ``global_orient``, pelvis
    moved to transl (one rotation matrix for all sets: the body model's forward pass places three)."""
    R = roma.rotvec_to_rotmat(params.global_orient)
    return tuple(torch.einsum("bij,bnj->bni", R, p - pelvis[:, None]) + params.transl[:, None] for p in points)
