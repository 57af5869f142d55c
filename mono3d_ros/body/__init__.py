"""Parametric human body models behind one interface (:class:`BodyModel`); no ROS.

Usage::

    import torch
    from mono3d_ros.body import load_body_model, POSE_JOINTS

    body = load_body_model()                      # anny (default); load_body_model("smplx", "/path/to/models")
    params = body.zero_params(batch_size=2)
    params.body_pose[:, POSE_JOINTS.index("left_knee"), 0] = 1.2   # bend the left knee (about x)
    params.transl[:] = torch.tensor([0.0, 0.0, 3.0])              # pelvis 3 m in front of a camera
    out = body(params)
    out.vertices, out.joints, out.coco17, out.body25  # (2, V, 3), (2, 20, 3), (2, 17, 3), (2, 25, 3)
    body.faces, body.part_ids, body.vertex_normals(out.vertices)
    body.part_mask("gluteus", "back")             # (V,) bool

Frame and parameter conventions: :mod:`mono3d_ros.body.base`.  To pose a body in a camera frame (y down,
z forward) with the body upright and facing the camera, use ``global_orient = [pi, 0, 0]`` (canonical y up ->
camera -y; canonical +z (the face) -> camera -z).
"""
from __future__ import annotations

import functools
from pathlib import Path

from mono3d_ros.body.base import (
    FOOT_LANDMARKS, JOINTS, LANDMARKS, POSE_JOINTS, BodyModel, BodyOutput, BodyParams, body25_from_landmarks,
    vertex_normals,
)
from mono3d_ros.body.parts import PART_ID, PARTS
from mono3d_ros.errors import UserError

__all__ = [
    "BodyModel", "BodyOutput", "BodyParams", "FOOT_LANDMARKS", "JOINTS", "LANDMARKS", "PARTS", "PART_ID",
    "POSE_JOINTS", "body25_from_landmarks", "load_body_model", "vertex_normals",
]


@functools.lru_cache(maxsize=4)
def load_body_model(kind: str = "anny", model_path: str | None = None, gender: str = "neutral") -> BodyModel:
    """One shared instance per (kind, model_path, gender) in this process (anny: its disk cache is built once).

    ``kind``: ``anny`` (default, ships its data) or ``smplx`` (needs the ``smplx`` package and ``model_path``).
    Do not modify the returned module in place.
    """
    if kind == "anny":
        from mono3d_ros.body.anny_model import AnnyBody

        return AnnyBody().eval()
    if kind == "smplx":
        if model_path is None:
            raise UserError("the SMPL-X body model needs a model path (folder with smplx/SMPLX_*.npz)")
        from mono3d_ros.body.smplx_model import SmplxBody

        return SmplxBody(Path(model_path), gender=gender).eval()
    raise UserError(f"unknown body model {kind!r}; expected 'anny' or 'smplx'")
