"""KITTI-like export of the driving simulator read back by mono3d_ros.datasets.kitti."""
from __future__ import annotations

import numpy as np
import pytest

from mono3d_ros.datasets.kitti import KittiDataset
from mono3d_ros.errors import UserError
from mono3d_ros.sim.driving import DriveSimulator
from mono3d_ros.sim.export_kitti import KittiWriter
from mono3d_ros.sim.presets import make_preset


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    sim = DriveSimulator(make_preset("source", width=160, height=48, seed=3), frames=3,
                         camera_names=("camera", "stereo_right", "side_left"))
    root = tmp_path_factory.mktemp("kitti")
    writer = KittiWriter(sim, root, drive=7)
    frames = []
    for frame in sim:
        writer.write(frame)
        frames.append(frame)
    writer.close()
    return sim, root, frames


def test_round_trip_images_depth_semantics(exported):
    sim, root, frames = exported
    ds = KittiDataset(root)
    assert len(ds) == 3
    s = ds[1]
    truth = frames[1].cameras["camera"]
    assert s.drive == "2000_01_01_drive_0007_sync" and s.frame_id == "0000000001"
    np.testing.assert_array_equal(s.image, truth.rgb)
    np.testing.assert_array_equal(s.semantic, truth.semantic)
    np.testing.assert_allclose(s.camera.K, truth.camera.K, atol=1e-6)
    valid = np.isfinite(truth.depth) & (np.round(truth.depth * 256) <= 65535)
    assert np.array_equal(np.isfinite(s.dense_depth), valid)
    np.testing.assert_allclose(s.dense_depth[valid], truth.depth[valid], atol=1 / 512 + 1e-6)
    lidar = np.isfinite(truth.lidar_depth)
    assert 0.02 < lidar.mean() < 0.9, "LiDAR depth should be sparse but present"
    assert np.array_equal(np.isfinite(s.sparse_depth), lidar)
    assert s.neighbours == (0, 2) and ds[0].neighbours == (None, 1) and ds[2].neighbours == (1, None)


def test_poses_and_extrinsics_match_simulator(exported):
    sim, root, frames = exported
    ds = KittiDataset(root)
    ref = np.linalg.inv(frames[0].cameras["camera"].T_world_cam)
    for cam_dir, name in (("image_02", "camera"), ("image_03", "stereo_right"), ("image_04", "side_left")):
        s = ds.load(2, cam_dir)
        np.testing.assert_allclose(s.pose, ref @ frames[2].cameras[name].T_world_cam, atol=1e-6)
        front = frames[2].cameras["camera"].T_world_cam
        np.testing.assert_allclose(s.T_ref_cam, np.linalg.inv(front) @ frames[2].cameras[name].T_world_cam,
                                   atol=1e-6)
    right = ds.load(0, "image_03")
    assert right.T_ref_cam[0, 3] == pytest.approx(0.54)  # stereo partner 0.54 m to the right
    assert ds[2].pose[2, 3] == pytest.approx(2.0, abs=0.05)  # 10 m/s at 10 Hz, mostly straight


def test_loader_errors_are_user_errors(tmp_path, exported):
    with pytest.raises(UserError):
        KittiDataset(tmp_path / "missing")
    with pytest.raises(UserError):
        KittiDataset(tmp_path)
    sim, root, _ = exported
    with pytest.raises(UserError):
        KittiWriter(sim, root, drive=7)  # drive folder exists already
