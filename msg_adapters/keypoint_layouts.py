"""2-D body keypoint layouts accepted on the keypoint topic (joint order = ``joint`` field index)."""
from __future__ import annotations

COCO17: tuple[str, ...] = (
    "nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip",
    "left_knee", "right_knee", "left_ankle", "right_ankle",
)

BODY25: tuple[str, ...] = (
    "nose", "neck", "right_shoulder", "right_elbow", "right_wrist", "left_shoulder", "left_elbow",
    "left_wrist", "mid_hip", "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee",
    "left_ankle", "right_eye", "left_eye", "right_ear", "left_ear", "left_big_toe", "left_small_toe",
    "left_heel", "right_big_toe", "right_small_toe", "right_heel",
)

LAYOUTS: dict[str, tuple[str, ...]] = {"coco17": COCO17, "body25": BODY25}


def layout(name: str) -> tuple[str, ...]:
    """Joint names of a layout (``coco17`` or ``body25``); ``ValueError`` for anything else."""
    try:
        return LAYOUTS[name.lower()]
    except KeyError:
        raise ValueError(f"unknown keypoint layout {name!r}; expected one of {sorted(LAYOUTS)}") from None
