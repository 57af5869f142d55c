"""Reader of OpenPose JSON keypoint files (``{"people": [{"pose_keypoints_2d": [x, y, c, ...]}]}``).

OpenPose writes BODY_25 (25 joints) or its older COCO model (18 joints, with a neck); files of COCO-17
keypoints in the same shape are accepted too. The source layout is told apart by the joint count and
converted by joint name to the requested layout (a joint the source lacks gets score 0).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from msg_adapters.keypoint_layouts import BODY25, COCO17, layout
from msg_adapters.keypoints import convert_layout

OPENPOSE_COCO18: tuple[str, ...] = (
    "nose", "neck", "right_shoulder", "right_elbow", "right_wrist", "left_shoulder", "left_elbow", "left_wrist",
    "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee", "left_ankle", "right_eye", "left_eye",
    "right_ear", "left_ear",
)
_SOURCE_LAYOUTS: dict[int, tuple[str, ...]] = {25: BODY25, 18: OPENPOSE_COCO18, 17: COCO17}


def parse_openpose(document: Any, layout_name: str = "body25") -> np.ndarray:
    """(persons, joints, 3) float32 keypoints in ``layout_name`` of a decoded OpenPose JSON document.

    People without body keypoints (an empty ``pose_keypoints_2d``) are skipped.
    """
    target = layout(layout_name)
    people = document.get("people") if isinstance(document, dict) else None
    if not isinstance(people, list):
        raise ValueError("OpenPose JSON needs a top-level 'people' list")
    persons = []
    for number, person in enumerate(people):
        values = _body_values(person)
        if not isinstance(values, list):
            raise ValueError(f"OpenPose person {number} has no 'pose_keypoints_2d' list")
        if values:
            persons.append(_person_keypoints(values, number, target))
    if not persons:
        return np.zeros((0, len(target), 3), np.float32)
    return np.stack(persons)


def _body_values(person: Any) -> Any:
    """The flat body keypoint list; OpenPose before 1.2 named it ``pose_keypoints``."""
    if not isinstance(person, dict):
        return None
    return person.get("pose_keypoints_2d", person.get("pose_keypoints"))


def _person_keypoints(values: list, number: int, target: tuple[str, ...]) -> np.ndarray:
    if len(values) % 3 or len(values) // 3 not in _SOURCE_LAYOUTS:
        raise ValueError(f"OpenPose person {number} has {len(values)} values; expected 3 x "
                         f"{' or '.join(map(str, _SOURCE_LAYOUTS))} joints")
    try:
        keypoints = np.asarray(values, dtype=np.float32).reshape(1, -1, 3)
    except (TypeError, ValueError):
        raise ValueError(f"OpenPose person {number} has non-numeric keypoint values") from None
    return convert_layout(keypoints, _SOURCE_LAYOUTS[keypoints.shape[1]], target)[0]


def read_openpose_json(path: str | Path, layout_name: str = "body25") -> np.ndarray:
    """(persons, joints, 3) keypoints of one OpenPose JSON file; ``ValueError`` if unreadable or malformed."""
    try:
        document = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"cannot read OpenPose file {path}: {error}") from None
    try:
        return parse_openpose(document, layout_name)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def read_openpose_folder(folder: str | Path, layout_name: str = "body25") -> list[tuple[str, np.ndarray]]:
    """``(file stem, keypoints)`` for every ``*.json`` in ``folder``, in file-name (= frame) order."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"OpenPose folder {folder} does not exist")
    return [(path.stem, read_openpose_json(path, layout_name)) for path in sorted(folder.glob("*.json"))]
