"""Depth TTA on the real KITTI demo clips (DeepV2D crops, 1088 x 192, consecutive frames at 10 Hz).

No ground truth comes with the clips, so metric plausibility is checked against the flat-road depth
``Z = fy h / (v - cy)`` of the KITTI camera (h = 1.65 m) in a patch of road at the bottom centre.
"""
from __future__ import annotations

import numpy as np
import pytest
import torch

from mono3d_ros.datasets import real_data_dir
from mono3d_ros.datasets.image_clips import load_image_clip
from mono3d_ros.depth.node_algorithm import make_algorithm

CLIPS = real_data_dir() / "deepv2d_kitti_demos"
pytestmark = pytest.mark.skipif(not CLIPS.exists(), reason=f"real sample data not found at {CLIPS}")
KITTI_CAMERA_HEIGHT_M = 1.65


def _road_ratio(depth: np.ndarray, fy: float, cy: float) -> float:
    """Median of predicted / flat-road depth over rows 5-30 from the bottom, 200 central columns."""
    h, w = depth.shape
    rows = np.arange(h - 30, h - 5)[:, None]
    ground = fy * KITTI_CAMERA_HEIGHT_M / (rows - cy)
    patch = depth[h - 30:h - 5, w // 2 - 100:w // 2 + 100]
    return float(np.nanmedian(patch / ground))


# The unaligned case adapts on the full 1088 x 192 image (~45 s on 2 cores): one clip of it is enough.
@pytest.mark.parametrize("clip,align", [("kitti_0", False), ("kitti_0", True), ("kitti_1", True)])
def test_real_clip_gives_finite_plausible_metric_depth_and_adapts(clip: str, align: bool) -> None:
    # Without scale alignment the network's own 320 x 96 resize brings fx to ~187 px, close to the source focal.
    # With it, these 192 px high crops shrink to ~317 x 56 (aligned to the lite model's 185.5 px source focal):
    # the window of the source's 96 rows is padded above and below the image instead of refused.
    data = load_image_clip(CLIPS / clip)
    algorithm = make_algorithm({"camera_height": KITTI_CAMERA_HEIGHT_M, "scale_alignment": align})
    before = [p.detach().clone() for p in algorithm.tta.student.parameters()]
    ratios = []
    for i, frame in enumerate(data.frames):
        result = algorithm.tta.process(frame, data.camera, 1_000_000_000 + i * 100_000_000)
        assert result is not None
        assert result.depth.shape == frame.shape[:2] and result.depth.dtype == np.float32
        valid = np.isfinite(result.depth)
        assert valid.mean() > 0.8 and (result.depth[valid] > 0).all()
        ratios.append(_road_ratio(result.depth, data.camera.fy, data.camera.cy))
    assert all(0.5 < r < 2.0 for r in ratios), ratios  # seen: see docs/depth_results.md
    assert algorithm.tta.frames_adapted >= len(data.frames) - 1
    after = list(algorithm.tta.student.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after)), "TTA did not change the weights"
