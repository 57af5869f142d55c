"""The message factory: both flavors, defaults complete enough to serialise, fast bulk construction."""
from __future__ import annotations

import numpy as np
import pytest

from mono3d_ros.bag.writer import typestore
from msg_adapters.factory import flavor_of, make, make_many

MESSAGE_TYPES = ["sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo", "sensor_msgs/msg/PointCloud2",
                 "sensor_msgs/msg/CompressedImage", "visualization_msgs/msg/Marker",
                 "visualization_msgs/msg/MarkerArray", "geometry_msgs/msg/PoseArray", "std_msgs/msg/Header"]


@pytest.mark.parametrize("msgtype", MESSAGE_TYPES)
def test_default_rosbags_messages_serialise_and_match_rclpy_defaults(msgtype: str) -> None:
    from rclpy.serialization import deserialize_message

    built = make(msgtype, "rosbags")
    assert flavor_of(built) == "rosbags" and flavor_of(make(msgtype)) == "rclpy"
    received = deserialize_message(bytes(typestore().serialize_cdr(built, msgtype)), type(make(msgtype)))
    if msgtype != "visualization_msgs/msg/Marker":  # rclpy's .msg defaults differ there (quaternion w = 1)
        assert received == make(msgtype)


def test_fixed_size_arrays_get_their_length() -> None:
    info = make("sensor_msgs/msg/CameraInfo", "rosbags")
    assert (info.k.shape, info.r.shape, info.p.shape, info.d.shape) == ((9,), (9,), (12,), (0,))


@pytest.mark.parametrize("flavor", ["rclpy", "rosbags"])
def test_make_many_equals_building_one_by_one(flavor: str) -> None:
    x, y, z = np.random.default_rng(0).normal(size=(3, 50))
    many = make_many("geometry_msgs/msg/Point", flavor, x=x, y=y, z=z)
    assert many == [make("geometry_msgs/msg/Point", flavor, x=a, y=b, z=c) for a, b, c in zip(x, y, z)]
    partial = make_many("geometry_msgs/msg/Point", flavor, z=z)  # other fields at their defaults
    assert [p.z for p in partial] == z.tolist() and all(p.x == 0.0 for p in partial)
    colours = make_many("std_msgs/msg/ColorRGBA", flavor, a=[1.0, 0.5], r=[0.1, 0.2], g=[0, 0], b=[0, 0])
    assert [(c.r, c.a) for c in colours] == [(0.1, 1.0), (0.2, 0.5)]


def test_make_many_rclpy_messages_serialise_like_constructed_ones() -> None:
    from geometry_msgs.msg import Point
    from rclpy.serialization import serialize_message

    fast = make_many("geometry_msgs/msg/Point", x=[1.5], y=[2.5], z=[-3.0])[0]
    assert serialize_message(fast) == serialize_message(Point(x=1.5, y=2.5, z=-3.0))


def test_errors() -> None:
    with pytest.raises(ValueError, match="unknown message flavor"):
        make("std_msgs/msg/Header", "ros1")
    with pytest.raises(ValueError, match="unknown message flavor"):
        make_many("geometry_msgs/msg/Point", "ros1", x=[1.0])
    with pytest.raises(ValueError, match="differ in length"):
        make_many("geometry_msgs/msg/Point", x=[1.0], y=[1.0, 2.0])
    with pytest.raises(TypeError, match="no field"):
        make("geometry_msgs/msg/Point", "rosbags", w=1.0)


def test_make_many_stores_the_field_types_rclpy_stores() -> None:
    points = make_many("geometry_msgs/msg/Point", x=np.array([1, 2]), y=np.array([3, 4]), z=np.array([5, 6]))
    assert all(type(value) is float for p in points for value in (p.x, p.y, p.z))
    assert points[1] == make("geometry_msgs/msg/Point", x=2.0, y=4.0, z=6.0)
