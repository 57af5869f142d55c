"""SSCBench-style voxel metrics (S4C ``evaluate_model_sscbench.py``) and rendered 2-D semantics mIoU.

Voxel metrics are accumulated over a dataset, per range: the first ``r / voxel_size`` voxels along x
(forward) and a centred crop of the same width along y (12.8, 25.6, 51.2 m).  Voxels count when GT is
not 255 and they lie in the camera's FOV mask; optionally, as S4C, empty GT voxels below the lowest
labelled occupied voxel of their column (z index < 7) are invalid too (unobserved ground).
IoU is occupied (label > 0) vs empty; per-class IoU for classes 1..C-1; mIoU is the mean over classes
with a non-empty union (classes neither present nor predicted are left out), reported with the list.
"""
from __future__ import annotations

import numpy as np

from mono3d_ros.labels import NUM_SSC_CLASSES, SSC_CLASSES, SSC_INVALID

SSCBENCH_RANGES_M = (12.8, 25.6, 51.2)


def additional_invalids(gt: np.ndarray, max_z: int = 7) -> np.ndarray:
    """Empty GT voxels (X, Y, Z) with no labelled occupied voxel at or below them in their column, z < max_z."""
    occupied = (gt > 0) & (gt != SSC_INVALID)
    seen_below = np.cumsum(occupied, axis=2) > 0
    invalid = (gt == 0) & ~seen_below
    invalid[:, :, max_z:] = False
    return invalid


def range_slices(shape: tuple[int, int, int], voxel_size: float, range_m: float) -> tuple[slice, slice]:
    """x slice (first voxels) and centred y slice covering ``range_m`` metres."""
    n = min(int(round(range_m / voxel_size)), shape[0])
    ny = min(n, shape[1])
    y0 = (shape[1] - ny) // 2
    return slice(0, n), slice(y0, y0 + ny)


def confusion(pred: np.ndarray, gt: np.ndarray, num_classes: int) -> np.ndarray:
    """Confusion matrix (gt rows, pred columns) of flat int arrays."""
    return np.bincount(gt.astype(np.int64) * num_classes + pred.astype(np.int64),
                       minlength=num_classes * num_classes).reshape(num_classes, num_classes)


def iou_from_confusion(cm: np.ndarray) -> np.ndarray:
    """Per-class IoU (NaN where the class is neither in GT nor predicted)."""
    tp = np.diag(cm).astype(np.float64)
    union = cm.sum(0) + cm.sum(1) - tp
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(union > 0, tp / union, np.nan)


class VoxelMetrics:
    """Accumulates SSCBench IoU / mIoU / per-class IoU over frames at several ranges."""

    def __init__(self, voxel_size: float = 0.2, ranges_m=SSCBENCH_RANGES_M, num_classes: int = NUM_SSC_CLASSES,
                 ground_invalids: bool = True) -> None:
        self.voxel_size, self.ranges, self.C = voxel_size, tuple(ranges_m), num_classes
        self.ground_invalids = ground_invalids
        self.cm = {r: np.zeros((num_classes, num_classes), np.int64) for r in self.ranges}

    def update(self, pred: np.ndarray, gt: np.ndarray, fov: np.ndarray) -> None:
        """Predicted labels, GT labels (255 invalid) and FOV mask, all (X, Y, Z)."""
        valid = fov & (gt != SSC_INVALID)
        if self.ground_invalids:
            valid &= ~additional_invalids(gt)
        for r in self.ranges:
            sx, sy = range_slices(gt.shape, self.voxel_size, r)
            v = valid[sx, sy]
            self.cm[r] += confusion(pred[sx, sy][v], gt[sx, sy][v], self.C)

    def compute(self) -> dict[float, dict]:
        """Per range: ``iou``, ``precision``, ``recall``, ``miou``, ``class_iou`` (name -> IoU or NaN)."""
        out = {}
        for r, cm in self.cm.items():
            occ_tp = cm[1:, 1:].sum()
            occ_fp = cm[0, 1:].sum()
            occ_fn = cm[1:, 0].sum()
            ious = iou_from_confusion(cm)[1:]
            out[r] = {
                "iou": _ratio(occ_tp, occ_tp + occ_fp + occ_fn),
                "precision": _ratio(occ_tp, occ_tp + occ_fp),
                "recall": _ratio(occ_tp, occ_tp + occ_fn),
                "miou": float(np.nanmean(ious)) if np.isfinite(ious).any() else float("nan"),
                "class_iou": {SSC_CLASSES[c]: float(v) for c, v in enumerate(ious, start=1)},
            }
        return out


class SemanticMetrics2D:
    """mIoU of 2-D label maps (rendered or pseudo) against true 2-D labels, over classes 1..C-1.

    Class 0 (empty/sky) is evaluated too but left out of the mean, like the voxel mIoU.
    """

    def __init__(self, num_classes: int = NUM_SSC_CLASSES) -> None:
        self.C = num_classes
        self.cm = np.zeros((num_classes, num_classes), np.int64)

    def update(self, pred: np.ndarray, gt: np.ndarray) -> None:
        valid = (gt != SSC_INVALID) & (pred != SSC_INVALID)
        self.cm += confusion(pred[valid], gt[valid], self.C)

    def compute(self) -> dict:
        ious = iou_from_confusion(self.cm)[1:]
        return {"miou": float(np.nanmean(ious)) if np.isfinite(ious).any() else float("nan"),
                "class_iou": {SSC_CLASSES[c]: float(v) for c, v in enumerate(ious, start=1)}}


def _ratio(a: float, b: float) -> float:
    return float(a) / float(b) if b > 0 else float("nan")


__all__ = ["VoxelMetrics", "SemanticMetrics2D", "additional_invalids", "range_slices", "confusion",
           "iou_from_confusion", "SSCBENCH_RANGES_M"]
