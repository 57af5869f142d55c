"""Loaders of the real KITTI demo clips and COCO keypoint annotations."""
from __future__ import annotations

import numpy as np
import pytest

from mono3d_ros.datasets import real_data_dir
from mono3d_ros.datasets.coco_keypoints import load_coco_keypoints
from mono3d_ros.datasets.image_clips import load_image_clip
from mono3d_ros.errors import UserError

KITTI = real_data_dir() / "deepv2d_kitti_demos"
COCO = real_data_dir() / "mmpose_coco_val2017" / "test_coco.json"


@pytest.mark.skipif(not KITTI.exists(), reason=f"real sample data not found at {KITTI}")
def test_kitti_demo_clips_load_with_their_intrinsics() -> None:
    for n in range(4):
        clip = load_image_clip(KITTI / f"kitti_{n}")
        assert len(clip.frames) == 5
        assert all(f.shape == (192, 1088, 3) for f in clip.frames)
        assert clip.camera.fx == pytest.approx(635.976, abs=1e-3)
        assert clip.camera.cy == pytest.approx(27.808, abs=1e-3)
        # consecutive frames of a moving car differ, but not completely
        diff = np.abs(clip.frames[1].astype(int) - clip.frames[0].astype(int)).mean()
        assert 1.0 < diff < 80.0


@pytest.mark.skipif(not COCO.exists(), reason=f"real sample data not found at {COCO}")
def test_coco_keypoints_load_per_image() -> None:
    persons = load_coco_keypoints(COCO)
    assert len(persons) == 4
    assert sum(p.keypoints.shape[0] for p in persons) == 12  # 14 annotations, 2 without keypoints
    first = next(p for p in persons if p.image_path.name == "000000000785.jpg")
    assert first.keypoints.shape == (1, 17, 3)
    assert first.keypoints[0, 0].tolist() == [367.0, 81.0, 1.0]
    for p in persons:
        labelled = p.keypoints[p.keypoints[..., 2] > 0]
        assert (labelled[:, 0] >= 0).all() and (labelled[:, 0] < p.width).all()
        assert p.image_path.exists()


def test_bad_folders_are_user_errors(tmp_path) -> None:
    with pytest.raises(UserError):
        load_image_clip(tmp_path)
    (tmp_path / "x.json").write_text("{}")
    with pytest.raises(UserError):
        load_coco_keypoints(tmp_path / "x.json")
