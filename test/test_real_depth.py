"""`mono3d bench real-depth`: LiDAR ground truth of the real DDAD-rig scene and the bench on two frames."""
from __future__ import annotations

import json

import numpy as np
import pytest

from mono3d_ros.datasets import real_data_dir
from mono3d_ros.datasets.dgp import camera_height_from_lidar, load_dgp_scene

SCENE = real_data_dir() / "tri_dgp_test_scene" / "scene_01"
needs_scene = pytest.mark.skipif(not SCENE.exists(), reason=f"real sample data not found at {SCENE}")


def test_camera_height_from_a_noisy_tilted_plane_with_clutter() -> None:
    rng = np.random.default_rng(0)
    x, z = rng.uniform(-8, 8, 3000), rng.uniform(2, 30, 3000)
    pitch = np.radians(2.0)  # road rising away from the camera
    y = 1.5 / np.cos(pitch) - np.tan(pitch) * z + rng.normal(0, 0.01, x.size)
    clutter = np.column_stack([rng.uniform(-8, 8, 1500), rng.uniform(-1, 1.2, 1500), rng.uniform(2, 30, 1500)])
    points = np.vstack([np.column_stack([x, y, z]), clutter])
    assert camera_height_from_lidar(points) == pytest.approx(1.5, abs=0.01)


@needs_scene
def test_lidar_lands_in_the_image_and_gives_the_calibrated_camera_height() -> None:
    sample = load_dgp_scene(SCENE)[0]
    uv, z = sample.camera.project(sample.lidar_cam[sample.lidar_cam[:, 2] > 0.1])
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < 1936) & (uv[:, 1] >= 0) & (uv[:, 1] < 1216)
    depth = sample.sparse_depth()
    assert 4000 < (depth > 0).sum() <= inside.sum() < 6000  # z-buffering only removes points
    assert (depth >= 0).all() and depth[depth > 0].min() > 1.0
    # The camera sits 1.355 m above the vehicle frame's origin (calibration), whose road surface is 0.0-0.2 m
    # lower in the LiDAR; the fitted road plane must agree with that.
    assert 1.35 < camera_height_from_lidar(sample.lidar_cam) < 1.6


@needs_scene
def test_bench_runs_on_two_frames(tmp_path, run_mono3d) -> None:
    out = tmp_path / "real_depth.json"
    result = run_mono3d("bench", "real-depth", "--frames", "2", "--rows", "scale_alignment,full_tta",
                        "--json", out, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "full_tta" in result.stdout and "load avg" in result.stdout
    flat = json.loads(out.read_text())
    assert flat["frames"] == 2 and 1.35 < flat["camera_height_m"] < 1.6
    for row in ("scale_alignment", "full_tta"):
        assert 0 < flat[f"{row}.abs_rel"] < 5 and 0 < flat[f"{row}.rmse"] < 80
        assert 0 <= flat[f"{row}.a1"] <= 1 and flat[f"{row}.coverage"] > 0.8
    assert flat["full_tta.frames_adapted"] == 2 and flat["scale_alignment.frames_adapted"] == 0


def test_unknown_row_is_a_user_error(run_mono3d) -> None:
    result = run_mono3d("bench", "real-depth", "--rows", "nope")
    assert result.returncode == 2 and "unknown row" in result.stderr
