"""Presets, the ``mono3d sim drive`` command, bag and SSCBench exports, and the committed sample bags."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from mono3d_ros.bag.writer import typestore
from mono3d_ros.cli import main as mono3d
from mono3d_ros.datasets.sscbench import SscbenchDataset
from mono3d_ros.labels import SSC_ID
from mono3d_ros.sim.presets import PRESETS, make_preset
from msg_adapters.image import image_to_depth, image_to_numpy
from msg_adapters.pointcloud2 import pointcloud2_to_numpy

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name,ratio,height", [("source", 720 / 1242, 1.65), ("ddad", 2180 / 1936, 1.63),
                                               ("waymo", 2000 / 1920, 2.12)])
def test_presets_keep_focal_to_width_ratio(name, ratio, height):
    for width in (160, 320, 640):
        preset = make_preset(name, width=width)
        assert preset.focal_px / width == pytest.approx(ratio)
        assert preset.camera_height == height
    assert make_preset(name, focal=500.0).focal_px == 500.0


def test_cli_rejects_bad_input(tmp_path, capsys):
    assert mono3d(["sim", "drive", "--size", "320by96", "--out", str(tmp_path / "a")]) == 2
    assert mono3d(["sim", "drive", "--preset", "nope", "--out", str(tmp_path / "a")]) == 2
    assert mono3d(["sim", "drive", "--condition", "snow", "--frames", "1", "--out", str(tmp_path / "a")]) == 2
    assert mono3d(["sim", "drive", "--format", "png", "--out", str(tmp_path / "a")]) == 2
    assert mono3d(["sim", "drive", "--height", "-1", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert err.count("mono3d: error:") == 5 and "Traceback" not in err


@pytest.fixture(scope="module")
def cli_export(tmp_path_factory):
    out = tmp_path_factory.mktemp("drive")
    code = mono3d(["sim", "drive", "--preset", "waymo", "--size", "96x64", "--condition", "night", "--frames", "3",
                   "--voxel-every", "2", "--cameras", "camera,stereo_right", "--seed", "5",
                   "--format", "bag,sscbench,kitti", "--out", str(out)])
    assert code == 0
    return out


def _messages(bag: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    with Reader(bag) as reader:
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(typestore().deserialize_cdr(raw, conn.msgtype))
    return out


def test_bag_export_has_standard_topics(cli_export):
    msgs = _messages(cli_export / "bag")
    for topic in ("/camera/image_raw", "/camera/camera_info", "/stereo_right/image_raw", "/gt/depth",
                  "/gt/semantic", "/gt/lidar_depth", "/gt/camera_pose", "/gt/stereo_right/camera_pose"):
        assert len(msgs[topic]) == 3, topic
    assert len(msgs["/gt/voxels"]) == 2  # frames 0 and 2
    image = msgs["/camera/image_raw"][0]
    assert (image.encoding, image.width, image.height) == ("rgb8", 96, 64)
    assert image.header.frame_id == "camera_optical_frame"
    assert msgs["/stereo_right/image_raw"][0].header.frame_id == "stereo_right_optical_frame"
    info = msgs["/camera/camera_info"][0]
    assert info.k[0] == pytest.approx(96 * 2000 / 1920)
    depth = image_to_depth(msgs["/gt/depth"][0])
    assert msgs["/gt/depth"][0].encoding == "32FC1" and np.isfinite(depth).mean() > 0.3
    semantic = image_to_numpy(msgs["/gt/semantic"][0])
    assert semantic.dtype == np.uint8 and semantic.max() <= 15
    cloud = pointcloud2_to_numpy(msgs["/gt/voxels"][0])
    assert set(cloud.dtype.names) == {"x", "y", "z", "label"} and len(cloud) > 1000
    assert np.all(cloud["label"] > 0) and np.all(cloud["z"] > 0)  # in front of the camera (optical z)
    left = msgs["/gt/camera_pose"][0].pose.position
    right = msgs["/gt/stereo_right/camera_pose"][0].pose.position
    assert np.hypot(left.x - right.x, left.y - right.y) == pytest.approx(0.54, abs=1e-6)
    night = image_to_numpy(image).mean()
    assert night < 80, "night images are dark"


def test_sscbench_export_round_trip(cli_export):
    ds = SscbenchDataset(cli_export / "sscbench")
    assert len(ds) == 2
    sample = ds[1]
    assert sample.frame == 2 and sample.labels.shape == (256, 256, 32) and sample.labels.dtype == np.uint8
    assert sample.fov.dtype == bool and sample.fov.sum() > sample.visible.sum() > 0
    assert sample.origin[2] == pytest.approx(-2.4), "grid lowered by two voxels for the 2.12 m camera"
    assert (sample.labels[:, :, 1] == SSC_ID["road"]).sum() > 100, "the road lies in the grid's second layer"
    assert sample.image.shape == (64, 96, 3) and sample.semantic.shape == (64, 96)
    right = ds.frame(sample.sequence, 2, "image_01")
    offset = np.linalg.inv(sample.T_world_cam) @ right.T_world_cam
    np.testing.assert_allclose(offset[:3, 3], [0.54, 0, 0], atol=1e-6)
    assert len(SscbenchDataset(cli_export / "sscbench", labelled_only=False)) == 3


def test_sample_bags_are_committed_and_small():
    total = 0
    for name in ("drive_source", "drive_shifted"):
        bag = REPO / "bags" / name
        assert (bag / "metadata.yaml").is_file(), f"run: mono3d sim sample-bags --force ({name} missing)"
        total += sum(f.stat().st_size for f in bag.iterdir())
        with Reader(bag) as reader:
            topics = {c.topic: c.msgcount for c in reader.connections}
        assert topics["/camera/image_raw"] >= 20 and topics["/gt/voxels"] >= 1
    assert total < 10e6
    assert set(PRESETS) >= {"source", "ddad", "waymo"}


def test_several_drives_with_consecutive_seeds(tmp_path):
    out = tmp_path / "kitti"
    assert mono3d(["sim", "drive", "--drives", "2", "--frames", "2", "--size", "64x24", "--cameras", "camera",
                   "--no-lidar", "--seed", "7", "--out", str(out)]) == 0
    from mono3d_ros.datasets.kitti import KittiDataset

    ds = KittiDataset(out)
    assert [d.name for d in ds.drives] == ["2000_01_01_drive_0007_sync", "2000_01_01_drive_0008_sync"]
    assert [s.neighbours for s in ds] == [(None, 1), (0, None), (None, 3), (2, None)]
    assert ds[0].sparse_depth is None and ds[0].dense_depth is not None  # --no-lidar
    assert not np.array_equal(ds[0].image, ds[2].image)
