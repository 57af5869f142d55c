"""Indoor world construction: dense labelled furniture, camera, settling, command-line options (no rendering)."""
from __future__ import annotations

import argparse

import numpy as np
import pytest

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.labels import INDOOR_CLASSES, INDOOR_ID
from mono3d_ros.sim.indoor_camera import intrinsics, invert, look_at
from mono3d_ros.sim.indoor_config import CameraConfig, RoomConfig
from mono3d_ros.sim.indoor_geometry import dense_ellipsoid, grid_box
from mono3d_ros.sim.indoor_room import build_room
from mono3d_ros.sim.indoor_settle import Support, fit_blend, settle_height


def test_grid_box_is_closed_outward_and_dense():
    box = grid_box((2.0, 0.6, 0.45), 0.03)
    assert box.is_watertight and box.is_winding_consistent
    assert box.volume == pytest.approx(2.0 * 0.6 * 0.45, rel=1e-6)  # positive: normals point outwards
    assert box.edges_unique_length.max() <= 0.03 * np.sqrt(2) + 1e-9  # grid cells <= spacing, diagonals included


def test_dense_ellipsoid_has_requested_spacing():
    bag = dense_ellipsoid((0.45, 0.45, 0.35), 0.03, flatten_below=-0.2)
    assert bag.is_watertight
    assert np.median(bag.edges_unique_length) <= 0.03
    assert bag.vertices[:, 2].min() == pytest.approx(-0.2)


@pytest.mark.parametrize("room", [0, 1, 2])
def test_rooms_have_every_class_with_labels_instances_and_normals(room):
    scene = build_room(RoomConfig(room=room))
    present = {INDOOR_CLASSES[i] for i in np.unique(scene.labels)}
    assert present == {"floor", "wall", "sofa", "bed", "beanbag", "table", "chair", "shelf"}
    assert len(scene.labels) == len(scene.vertices) == len(scene.instances)
    normals = scene.vertex_normals()
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)
    # scan-like density on deformable parts: median edge length at most the spacing
    soft = scene.deformable_mask
    edges = scene.faces[soft[scene.faces].all(axis=1)][:, [0, 1]]
    lengths = np.linalg.norm(scene.vertices[edges[:, 0]] - scene.vertices[edges[:, 1]], axis=1)
    assert np.median(lengths) <= 0.03 + 1e-9
    # each face belongs to one class (parts never share vertices)
    assert np.all(scene.labels[scene.faces] == scene.labels[scene.faces[:, :1]])
    # everything inside the room, on or above the floor
    floor = scene.vertices[scene.labels == INDOOR_ID["floor"]]
    assert scene.vertices[:, 2].min() >= -1e-9
    assert np.all(scene.vertices[:, :2] >= floor[:, :2].min(0) - 1e-9)
    assert np.all(scene.vertices[:, :2] <= floor[:, :2].max(0) + 1e-9)


def test_room_layouts_differ_and_pinned_fields_apply():
    a, b = build_room(RoomConfig(room=0)), build_room(RoomConfig(room=1))
    assert not np.allclose(a.get("sofa").footprint, b.get("sofa").footprint)
    pinned = build_room(RoomConfig(room=0, sofa_seat_height=0.5, width=6.0))
    assert pinned.get("sofa").top == pytest.approx(0.5)
    assert pinned.vertices[:, 0].max() == pytest.approx(6.0)
    again = build_room(RoomConfig(room=0))
    assert np.array_equal(a.vertices, again.vertices)  # deterministic


def test_furniture_footprints_do_not_overlap():
    for room in range(6):
        items = [f for f in build_room(RoomConfig(room=room)).furniture]
        for i, p in enumerate(items):
            for q in items[i + 1:]:
                overlap = np.minimum(p.footprint[1], q.footprint[1]) - np.maximum(p.footprint[0], q.footprint[0])
                assert np.any(overlap <= 0), f"room {room}: {p.name} overlaps {q.name}"


def test_kinect_intrinsics_scale_with_width_and_keep_square_pixels():
    cam = intrinsics(CameraConfig(width=640, height=360))
    assert isinstance(cam, PinholeCamera)
    assert cam.fx == pytest.approx(1060.53 / 3) and cam.fy == pytest.approx(1060.39 / 3)
    assert cam.cx == pytest.approx((951.30 + 0.5) / 3 - 0.5)
    taller = intrinsics(CameraConfig(width=640, height=480))
    assert taller.fx == cam.fx and taller.cy - cam.cy == pytest.approx(60.0)


def test_look_at_puts_the_target_on_the_optical_axis():
    T = look_at(np.array([1.0, 0.3, 1.7]), np.array([2.0, 4.0, 0.6]))
    target_cam = invert(T) @ np.array([2.0, 4.0, 0.6, 1.0])
    assert target_cam[:2] == pytest.approx([0.0, 0.0], abs=1e-9) and target_cam[2] > 0
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    assert (T[:3, :3] @ [0, 1, 0])[2] < 0  # image y points down in the room


def test_settle_rests_on_the_highest_support_and_sinks_into_soft_ones():
    body = np.array([[0.0, 0.0, -0.9], [0.5, 0.0, -0.3]])  # a foot and a buttock, pelvis at z = 0
    floor = Support(np.array([[-5.0, -5.0], [5.0, 5.0]]), 0.0)
    seat = Support(np.array([[0.4, -0.2], [0.6, 0.2]]), 0.45, sink=0.05)
    assert settle_height(body, [floor]) == pytest.approx(0.9)
    assert settle_height(body, [floor, seat]) == pytest.approx(0.9)  # the feet hold the body above the seat
    short_legs = body + np.array([[0.0, 0.0, 0.3], [0.0, 0.0, 0.0]])
    assert settle_height(short_legs, [floor, seat]) == pytest.approx(0.45 - 0.05 + 0.3)  # rests, pressed in
    # the foot rises with w: the blend where foot and seat requirements meet
    w = fit_blend(lambda w: body + np.array([[0.0, 0.0, 0.4 * w], [0.0, 0.0, 0.0]]), [floor, seat], 1)
    assert 0.9 - 0.4 * w == pytest.approx(0.7, abs=1e-3)


def _parse(*argv: str) -> argparse.Namespace:
    from mono3d_ros.sim import cli_indoor

    parser = argparse.ArgumentParser()
    cli_indoor.add_arguments(parser)
    return parser.parse_args(list(argv))


def test_every_config_field_is_a_command_line_option():
    from mono3d_ros.sim.cli_indoor import config_from_args

    cfg = config_from_args(_parse("--out", "x", "--room", "3", "--motion", "lie", "--frames", "12", "--seed", "5",
                                  "--size", "320x180", "--people", "2", "--room-width", "6.5", "--room-mirror", "true",
                                  "--camera-mount-height", "1.7", "--person-height", "0.3", "--motion-sink", "0.04",
                                  "--deform-sigma", "0.08", "--keypoints-miss-rate", "0.1", "--target", "bed"))
    assert (cfg.room.room, cfg.room.width, cfg.room.mirror) == (3, 6.5, True)
    assert (cfg.camera.width, cfg.camera.height, cfg.camera.mount_height) == (320, 180, 1.7)
    assert (cfg.motion.motion, cfg.motion.frames, cfg.motion.sink, cfg.motion.target) == ("lie", 12, 0.04, "bed")
    assert (cfg.person.height, cfg.deform.sigma, cfg.keypoints.miss_rate) == (0.3, 0.08, 0.1)
    assert (cfg.seed, cfg.people) == (5, 2)
    assert cfg.room.deformable_spacing == 0.03 and cfg.person.gender is None  # defaults kept


def test_user_errors_are_one_line(run_mono3d, tmp_path):
    result = run_mono3d("sim", "indoor", "--motion", "lean", "--target", "sofa", "--out", str(tmp_path / "b"))
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1] == \
        "mono3d: error: motion lean cannot use 'sofa'; choose from ('table',)"
