"""Semantic label sets shared by the simulator, the occupancy model and the marker palettes.

Driving: the SSCBench unified label set (ids 0-15; 0 = unlabeled/empty, sky is empty; 255 = invalid),
as listed in SSCBench's ``label_maps.yaml``.  Indoor: a small scan-like label set for the MoCap scenes.
"""
from __future__ import annotations

import numpy as np

SSC_CLASSES: tuple[str, ...] = (
    "empty", "car", "bicycle", "motorcycle", "truck", "other-vehicle", "person", "road",
    "sidewalk", "building", "fence", "vegetation", "terrain", "pole", "traffic-sign", "other-object",
)
SSC_ID = {name: i for i, name in enumerate(SSC_CLASSES)}
SSC_INVALID = 255
NUM_SSC_CLASSES = len(SSC_CLASSES)

# SemanticKITTI / SSCBench style colours (RGB, uint8), one per class id.
SSC_PALETTE = np.array([
    (0, 0, 0), (100, 150, 245), (100, 230, 245), (30, 60, 150), (80, 30, 180), (0, 0, 255),
    (255, 30, 30), (255, 0, 255), (75, 0, 75), (255, 200, 0), (255, 120, 50), (0, 175, 0),
    (150, 240, 80), (255, 240, 150), (255, 0, 0), (50, 255, 255),
], dtype=np.uint8)

# Cityscapes trainId -> unified id (for users who bring a Cityscapes segmenter).
CITYSCAPES_TO_SSC = np.array([7, 8, 9, 9, 10, 13, 15, 14, 11, 12, 0, 6, 0, 1, 4, 5, 5, 3, 2], dtype=np.uint8)

INDOOR_CLASSES: tuple[str, ...] = (
    "unlabeled", "floor", "wall", "sofa", "bed", "beanbag", "table", "chair", "shelf", "person",
)
INDOOR_ID = {name: i for i, name in enumerate(INDOOR_CLASSES)}
INDOOR_DEFORMABLE: tuple[str, ...] = ("sofa", "bed", "beanbag")
INDOOR_PALETTE = np.array([
    (0, 0, 0), (127, 127, 127), (200, 200, 190), (180, 60, 60), (70, 110, 190), (220, 160, 40),
    (140, 90, 50), (90, 160, 90), (160, 120, 200), (255, 200, 160),
], dtype=np.uint8)


def colorize(labels: np.ndarray, palette: np.ndarray = SSC_PALETTE) -> np.ndarray:
    """RGB image (..., 3) uint8 of a label array; ids outside the palette (e.g. 255) become white."""
    labels = np.asarray(labels)
    out = np.full(labels.shape + (3,), 255, dtype=np.uint8)
    inside = labels < len(palette)
    out[inside] = palette[labels[inside]]
    return out
