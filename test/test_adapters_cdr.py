"""Round trips through real CDR bytes: rosbags-built -> rosbags CDR -> rclpy message, and rclpy -> rosbags."""
from __future__ import annotations

import importlib
from typing import Any

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from mono3d_ros.bag.writer import typestore
from mono3d_ros.camera import PinholeCamera
from msg_adapters.camera_info import camera_info_to_camera, camera_to_camera_info
from msg_adapters.header import make_header, stamp_to_ns
from msg_adapters.image import image_to_numpy, numpy_to_image

RNG = np.random.default_rng(3)


def rclpy_class(msgtype: str) -> type:
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def rosbags_to_rclpy(msg: Any) -> Any:
    data = bytes(typestore().serialize_cdr(msg, msg.__msgtype__))
    return deserialize_message(data, rclpy_class(msg.__msgtype__))


def rclpy_to_rosbags(msg: Any, msgtype: str) -> Any:
    return typestore().deserialize_cdr(serialize_message(msg), msgtype)


@pytest.mark.parametrize("direction", ["rosbags->rclpy", "rclpy->rosbags"])
@pytest.mark.parametrize("encoding, dtype, channels", [
    ("rgb8", np.uint8, 3), ("bgra8", np.uint8, 4), ("mono8", np.uint8, 1), ("mono16", np.uint16, 1),
    ("16UC1", np.uint16, 1), ("32FC1", np.float32, 1),
])
def test_image_through_cdr(direction: str, encoding: str, dtype: type, channels: int) -> None:
    shape = (6, 9) if channels == 1 else (6, 9, channels)
    pixels = RNG.integers(0, 60000, size=shape).astype(dtype)
    header = make_header(1_700_000_000_123_456_789, "camera_optical_frame")
    if direction == "rosbags->rclpy":
        received = rosbags_to_rclpy(numpy_to_image(pixels, encoding, header, flavor="rosbags"))
    else:
        received = rclpy_to_rosbags(numpy_to_image(pixels, encoding, header), "sensor_msgs/msg/Image")
    assert stamp_to_ns(received.header.stamp) == 1_700_000_000_123_456_789
    assert received.header.frame_id == "camera_optical_frame"
    np.testing.assert_array_equal(image_to_numpy(received), pixels)


@pytest.mark.parametrize("direction", ["rosbags->rclpy", "rclpy->rosbags"])
def test_camera_info_through_cdr(direction: str) -> None:
    camera = PinholeCamera(np.array([[720.0, 0, 310.2], [0, 718.0, 95.1], [0, 0, 1]]), 640, 192,
                           np.array([0.1, -0.2, 0.0, 0.0, 0.05, 0.0, 0.0, 0.01]), "rational_polynomial")
    if direction == "rosbags->rclpy":
        received = rosbags_to_rclpy(camera_to_camera_info(camera, flavor="rosbags"))
    else:
        received = rclpy_to_rosbags(camera_to_camera_info(camera), "sensor_msgs/msg/CameraInfo")
    back = camera_info_to_camera(received)
    np.testing.assert_array_equal(back.K, camera.K)
    np.testing.assert_array_equal(back.D, camera.D)
    assert back.distortion_model == "rational_polynomial"


@pytest.mark.parametrize("direction", ["rosbags->rclpy", "rclpy->rosbags"])
def test_pointcloud2_with_every_datatype_through_cdr(direction: str) -> None:
    from msg_adapters.pointcloud2 import POINTFIELD_DTYPES, numpy_to_pointcloud2, pointcloud2_to_numpy

    dtype = np.dtype([(f"f{code}", element, (2,)) for code, element in POINTFIELD_DTYPES.items()])
    points = np.zeros((3, 4), dtype)
    for name in dtype.names:
        points[name] = RNG.integers(0, 100, size=points[name].shape)
    if direction == "rosbags->rclpy":
        received = rosbags_to_rclpy(numpy_to_pointcloud2(points, flavor="rosbags"))
    else:
        received = rclpy_to_rosbags(numpy_to_pointcloud2(points), "sensor_msgs/msg/PointCloud2")
    back = pointcloud2_to_numpy(received, keep_organised=True)
    for name in dtype.names:
        np.testing.assert_array_equal(back[name], points[name])


@pytest.mark.parametrize("direction", ["rosbags->rclpy", "rclpy->rosbags"])
def test_keypoints_through_cdr(direction: str) -> None:
    from msg_adapters.keypoints import keypoints_to_pointcloud2, pointcloud2_to_keypoints

    keypoints = RNG.uniform(0, 100, size=(2, 25, 3)).astype(np.float32)
    if direction == "rosbags->rclpy":
        received = rosbags_to_rclpy(keypoints_to_pointcloud2(keypoints, flavor="rosbags"))
    else:
        received = rclpy_to_rosbags(keypoints_to_pointcloud2(keypoints), "sensor_msgs/msg/PointCloud2")
    np.testing.assert_array_equal(pointcloud2_to_keypoints(received, "body25"), keypoints)


@pytest.mark.parametrize("direction", ["rosbags->rclpy", "rclpy->rosbags"])
def test_marker_array_through_cdr(direction: str) -> None:
    from msg_adapters.markers import delete_all_marker, marker_array, marker_to_numpy, triangle_list_marker

    vertices = RNG.normal(size=(5, 3))
    faces = np.array([[0, 1, 2], [2, 3, 4]])
    colors = RNG.random((5, 4))
    flavor = "rosbags" if direction == "rosbags->rclpy" else "rclpy"
    array = marker_array([delete_all_marker(flavor=flavor),
                          triangle_list_marker(vertices, faces, colors, make_header(3, "cam", flavor), "body", 1,
                                               flavor)], flavor)
    if direction == "rosbags->rclpy":
        received = rosbags_to_rclpy(array)
    else:
        received = rclpy_to_rosbags(array, "visualization_msgs/msg/MarkerArray")
    mesh = received.markers[1]
    assert (mesh.ns, mesh.id, mesh.header.frame_id, mesh.pose.orientation.w) == ("body", 1, "cam", 1.0)
    points, point_colors = marker_to_numpy(mesh)
    np.testing.assert_array_equal(points, vertices[faces.ravel()])
    np.testing.assert_allclose(point_colors, colors[faces.ravel()], rtol=1e-6)  # float32 on the wire


@pytest.mark.parametrize("direction", ["rosbags->rclpy", "rclpy->rosbags"])
def test_compressed_through_cdr(direction: str) -> None:
    from msg_adapters.compressed import compressed_to_numpy, numpy_to_compressed

    pixels = RNG.integers(0, 256, size=(8, 10, 3)).astype(np.uint8)
    if direction == "rosbags->rclpy":
        received = rosbags_to_rclpy(numpy_to_compressed(pixels, "rgb8", codec="png", flavor="rosbags"))
    else:
        received = rclpy_to_rosbags(numpy_to_compressed(pixels, "rgb8", codec="png"), "sensor_msgs/msg/CompressedImage")
    decoded, encoding = compressed_to_numpy(received)
    assert encoding == "rgb8"
    np.testing.assert_array_equal(decoded, pixels)
