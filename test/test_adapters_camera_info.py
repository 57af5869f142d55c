"""CameraInfo <-> PinholeCamera: round trips, ROI/binning/rescale against hand-computed answers, bad input."""
from __future__ import annotations

import numpy as np
import pytest

from mono3d_ros.camera import PinholeCamera
from msg_adapters.camera_info import camera_info_to_camera, camera_to_camera_info, rescaled
from msg_adapters.header import make_header

FLAVORS = ["rclpy", "rosbags"]


def kitti_like(cx: float = 300.0, cy: float = 90.0) -> PinholeCamera:
    K = np.array([[500.0, 0, cx], [0, 480.0, cy], [0, 0, 1]])
    return PinholeCamera(K, 640, 192, np.array([-0.1, 0.02, 0.001, -0.002, 0.0]), "plumb_bob")


@pytest.mark.parametrize("flavor", FLAVORS)
def test_round_trip(flavor: str) -> None:
    camera = kitti_like()
    msg = camera_to_camera_info(camera, make_header(42, "camera_optical_frame", flavor), flavor)
    assert (msg.width, msg.height, msg.distortion_model) == (640, 192, "plumb_bob")
    np.testing.assert_array_equal(np.asarray(msg.r).reshape(3, 3), np.eye(3))
    np.testing.assert_array_equal(np.asarray(msg.p).reshape(3, 4), np.hstack([camera.K, np.zeros((3, 1))]))
    back = camera_info_to_camera(msg)
    np.testing.assert_array_equal(back.K, camera.K)
    np.testing.assert_array_equal(back.D, camera.D)
    assert (back.width, back.height, back.distortion_model) == (640, 192, "plumb_bob")


def test_rescale_to_half_resolution_uses_pixel_centres() -> None:
    camera = camera_info_to_camera(camera_to_camera_info(kitti_like()), 320, 96)
    # u' = (u + 0.5) * s - 0.5 with s = 0.5
    np.testing.assert_allclose(camera.K, [[250, 0, 149.75], [0, 240, 44.75], [0, 0, 1]])
    assert (camera.width, camera.height) == (320, 96)


def test_rescale_refuses_a_different_aspect_ratio() -> None:
    with pytest.raises(ValueError, match="does not match the CameraInfo size 640x192"):
        camera_info_to_camera(camera_to_camera_info(kitti_like()), 640, 480)
    assert rescaled(kitti_like(), 640, 480, max_aspect_change=10).height == 480


def test_roi_crops_the_principal_point() -> None:
    msg = camera_to_camera_info(kitti_like())
    msg.roi.x_offset, msg.roi.y_offset, msg.roi.width, msg.roi.height = 100, 20, 200, 100
    camera = camera_info_to_camera(msg)
    assert (camera.width, camera.height) == (200, 100)
    np.testing.assert_allclose(camera.K, [[500, 0, 200], [0, 480, 70], [0, 0, 1]])


def test_binning_by_two_and_by_three() -> None:
    msg = camera_to_camera_info(kitti_like(), flavor="rosbags")
    msg.binning_x = msg.binning_y = 2
    camera = camera_info_to_camera(msg)
    assert (camera.width, camera.height) == (320, 96)
    np.testing.assert_allclose(camera.K, [[250, 0, 149.75], [0, 240, 44.75], [0, 0, 1]])
    msg.binning_x, msg.binning_y = 3, 1
    camera = camera_info_to_camera(msg)
    assert (camera.width, camera.height) == (213, 192)  # 640 // 3, the partial bin dropped
    np.testing.assert_allclose(camera.K[0], [500 / 3, 0, (300 + 0.5) / 3 - 0.5])
    np.testing.assert_allclose(camera.K[1], [0, 480, 90])


def test_roi_then_binning() -> None:
    msg = camera_to_camera_info(kitti_like())
    msg.roi.x_offset, msg.roi.y_offset, msg.roi.width, msg.roi.height = 100, 20, 200, 100
    msg.binning_x = msg.binning_y = 2
    camera = camera_info_to_camera(msg)
    assert (camera.width, camera.height) == (100, 50)
    np.testing.assert_allclose(camera.K, [[250, 0, 99.75], [0, 240, 34.75], [0, 0, 1]])


def test_projection_matrix_option() -> None:
    msg = camera_to_camera_info(kitti_like())
    msg.p = [400.0, 0, 310, 0, 0, 400.0, 95, 0, 0, 0, 1, 0]
    np.testing.assert_allclose(camera_info_to_camera(msg, use_projection=True).K,
                               [[400, 0, 310], [0, 400, 95], [0, 0, 1]])


@pytest.mark.parametrize("flavor", FLAVORS)
def test_default_message_is_reported_as_missing(flavor: str) -> None:
    from msg_adapters.factory import make

    with pytest.raises(ValueError, match="CameraInfo missing or all zeros"):
        camera_info_to_camera(make("sensor_msgs/msg/CameraInfo", flavor))


@pytest.mark.parametrize("edit, message", [
    (lambda m: setattr(m, "k", [0.0] * 9), "missing or all zeros"),
    (lambda m: setattr(m, "width", 0), "missing or all zeros"),
    (lambda m: setattr(m, "k", [np.nan] + [0.0] * 8), "NaN or infinite"),
    (lambda m: setattr(m, "k", [-5.0, 0, 1, 0, 5.0, 1, 0, 0, 1]), "positive focal"),
    (lambda m: setattr(m, "k", [5.0, 0, 1, 0, 5.0, 1, 0, 0, 0]), "last row"),
    (lambda m: setattr(m.roi, "width", 700) or setattr(m.roi, "height", 10), "ROI"),
    (lambda m: setattr(m, "binning_x", 1000), "binning"),
])
def test_bad_camera_info_raises_value_error(edit, message: str) -> None:
    msg = camera_to_camera_info(kitti_like())
    edit(msg)
    with pytest.raises(ValueError, match=message):
        camera_info_to_camera(msg)
