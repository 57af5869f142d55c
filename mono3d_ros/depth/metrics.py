"""Standard monocular depth metrics (Eigen et al.; Monodepth2's ``compute_depth_errors``).

absRel, sqRel, RMSE, RMSE log and delta < 1.25^k over valid ground-truth pixels (finite, within
``[min_depth, max_depth]``), optionally after per-frame median scaling; predictions are clamped to the
same range.  Per-frame dicts are averaged over frames with :class:`MetricMean`.
"""
from __future__ import annotations

import numpy as np

METRIC_NAMES = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")


def depth_errors(gt: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    """Metrics of matching 1-D arrays of positive depths."""
    gt, pred = np.asarray(gt, np.float64), np.asarray(pred, np.float64)
    ratio = np.maximum(gt / pred, pred / gt)
    return {
        "abs_rel": float(np.mean(np.abs(gt - pred) / gt)),
        "sq_rel": float(np.mean((gt - pred) ** 2 / gt)),
        "rmse": float(np.sqrt(np.mean((gt - pred) ** 2))),
        "rmse_log": float(np.sqrt(np.mean((np.log(gt) - np.log(pred)) ** 2))),
        "a1": float(np.mean(ratio < 1.25)),
        "a2": float(np.mean(ratio < 1.25 ** 2)),
        "a3": float(np.mean(ratio < 1.25 ** 3)),
    }


def evaluate_depth(pred: np.ndarray, gt: np.ndarray, min_depth: float = 1e-3, max_depth: float = 80.0,
                   median_scaling: bool = False, mask: np.ndarray | None = None) -> dict[str, float] | None:
    """Metrics of one predicted depth image against ground truth of the same shape (NaN/0 = no GT).

    Pixels where the prediction is not finite count as invalid GT too (the node publishes NaN where it has no
    depth; the caller decides whether that coverage matters and gets it as ``coverage``).  Returns None when no
    pixel is valid.  ``median_scale`` in the result is the factor applied (1 without median scaling).
    """
    pred, gt = np.asarray(pred, np.float64), np.asarray(gt, np.float64)
    if pred.shape != gt.shape:
        raise ValueError(f"prediction {pred.shape} and ground truth {gt.shape} differ in shape")
    with np.errstate(invalid="ignore"):
        has_gt = np.isfinite(gt) & (gt > min_depth) & (gt < max_depth)
    if mask is not None:
        has_gt &= mask
    valid = has_gt & np.isfinite(pred) & (pred > 0)
    if not valid.any():
        return None
    g, p = gt[valid], pred[valid]
    scale = float(np.median(g) / np.median(p)) if median_scaling else 1.0
    p = np.clip(p * scale, min_depth, max_depth)
    return depth_errors(g, p) | {"median_scale": scale, "coverage": float(valid.sum() / has_gt.sum())}


class MetricMean:
    """Running mean of per-frame metric dicts (frames without valid pixels are skipped and counted)."""

    def __init__(self) -> None:
        self.sums: dict[str, float] = {}
        self.count = 0
        self.skipped = 0

    def add(self, metrics: dict[str, float] | None) -> None:
        if metrics is None:
            self.skipped += 1
            return
        for k, v in metrics.items():
            self.sums[k] = self.sums.get(k, 0.0) + v
        self.count += 1

    def mean(self) -> dict[str, float]:
        return {k: v / self.count for k, v in self.sums.items()} if self.count else {}


def depth_profile(pred: np.ndarray) -> dict[str, float]:
    """Shape of predicted depth maps (N, H, W): percentiles over all pixels and the median depth of the top,
    middle and bottom image row (a degenerate self-supervised model shows as a bottom row at the minimum depth
    or a top row nearer than the middle one)."""
    pred = np.asarray(pred, np.float64)
    p1, p50, p99 = np.percentile(pred, (1, 50, 99))
    rows = pred.shape[1]
    top, mid, bottom = (float(np.median(pred[:, r])) for r in (0, rows // 2, rows - 1))
    return {"depth_p1": float(p1), "depth_p50": float(p50), "depth_p99": float(p99),
            "row_top": top, "row_mid": mid, "row_bottom": bottom}
