"""Body-part segmentation per vertex, shared by the body models (contact priors, colouring)."""
from __future__ import annotations

import numpy as np

PARTS: tuple[str, ...] = (
    "head", "torso", "back", "gluteus", "left_upper_arm", "right_upper_arm", "left_forearm", "right_forearm",
    "left_hand", "right_hand", "left_thigh", "right_thigh", "left_leg", "right_leg", "left_foot", "right_foot",
)
PART_ID = {name: i for i, name in enumerate(PARTS)}


def segment_parts(rest_vertices: np.ndarray, rest_normals: np.ndarray, limb_part: list[str | None],
                  hip_height: float, shoulder_height: float) -> np.ndarray:
    """Part id per vertex from the part of its dominant skinning joint (``None`` = pelvis/spine/collar family).

    Canonical rest frame (y up, body facing +z).  Torso-family vertices whose normal faces backwards
    (n_z < -0.3) below the shoulders are ``back`` above hip height + 8 cm and ``gluteus`` below; thigh vertices
    facing backwards within 15 cm below the hips are ``gluteus`` too (buttocks are skinned to the upper legs);
    other torso-family vertices are ``torso``.
    """
    y, nz = rest_vertices[:, 1], rest_normals[:, 2]
    facing_back = nz < -0.3
    parts = np.empty(len(rest_vertices), dtype=np.int64)
    for i, part in enumerate(limb_part):
        if part is None:
            if facing_back[i] and y[i] <= shoulder_height:
                part = "back" if y[i] > hip_height + 0.08 else "gluteus"
            else:
                part = "torso"
        elif part.endswith("thigh") and facing_back[i] and y[i] > hip_height - 0.15:
            part = "gluteus"
        parts[i] = PART_ID[part]
    return parts
