"""DGP (DDAD rig) loader on the real test scene: calibration, images and LiDAR-projected depth."""
from __future__ import annotations

import numpy as np
import pytest

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.datasets import real_data_dir
from mono3d_ros.datasets.dgp import load_dgp_scene, pose_to_matrix, project_to_depth
from mono3d_ros.errors import UserError

SCENE = real_data_dir() / "tri_dgp_test_scene" / "scene_01"
needs_scene = pytest.mark.skipif(not SCENE.exists(), reason=f"real sample data not found at {SCENE}")


def test_pose_to_matrix_quaternion_convention() -> None:
    # 90 degrees about z: (qw, qz) = (cos 45, sin 45) maps x to y.
    s = np.sqrt(0.5)
    T = pose_to_matrix({"rotation": {"qw": s, "qx": 0, "qy": 0, "qz": s}, "translation": {"x": 1, "y": 2, "z": 3}})
    np.testing.assert_allclose(T[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [1, 2, 3])


def test_project_to_depth_keeps_the_nearest_return() -> None:
    cam = PinholeCamera.from_fov(8, 6, fx=4.0)
    points = np.array([[0.0, 0.0, 5.0], [0.0, 0.0, 3.0], [100.0, 0.0, 1.0], [0.0, 0.0, -2.0]])
    depth = project_to_depth(points, cam)
    v, u = int(round(cam.cy)), int(round(cam.cx))
    assert depth[v, u] == pytest.approx(3.0)
    assert (depth > 0).sum() == 1  # off-image and behind-camera points are dropped


@needs_scene
def test_real_scene_loads_with_plausible_lidar_depth() -> None:
    samples = load_dgp_scene(SCENE)
    assert len(samples) == 3
    for s in samples:
        assert s.image.shape == (1216, 1936, 3) and s.image.dtype == np.uint8
        assert s.camera.fx == pytest.approx(2167.69, abs=0.01)
        depth = s.sparse_depth()
        valid = depth[depth > 0]
        assert 3000 < valid.size < 10000          # ~5k LiDAR returns land on the front camera
        assert 3.0 < valid.min() and valid.max() < 200.0
        assert 5.0 < np.median(valid) < 40.0      # a street scene, not a sky or a wall
        # Returns in the lower image half are the road ahead: nearer than those in the upper half.
        lower, upper = depth[800:], depth[:500]
        assert np.median(lower[lower > 0]) < np.median(upper[upper > 0])
    stamps = [s.stamp_us for s in samples]
    assert stamps == sorted(stamps) and 0.9e6 < stamps[1] - stamps[0] < 1.1e6


def test_not_a_scene_folder_is_a_user_error(tmp_path) -> None:
    with pytest.raises(UserError, match="not a DGP scene folder"):
        load_dgp_scene(tmp_path)
