"""PoseArray of joints: positions round-trip, identity orientations, CDR, bad input."""
from __future__ import annotations

import numpy as np
import pytest

from msg_adapters.header import make_header
from msg_adapters.poses import points_to_pose_array, pose_array_to_points


@pytest.mark.parametrize("flavor", ["rclpy", "rosbags"])
def test_round_trip_with_identity_orientation(flavor: str) -> None:
    joints = np.random.default_rng(5).normal(size=(2 * 17, 3))
    msg = points_to_pose_array(joints, make_header(11, "camera_optical_frame", flavor), flavor)
    assert msg.header.frame_id == "camera_optical_frame" and len(msg.poses) == 34
    assert all((p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w) == (0, 0, 0, 1)
               for p in msg.poses)
    np.testing.assert_array_equal(pose_array_to_points(msg), joints)


def test_through_cdr() -> None:
    from geometry_msgs.msg import PoseArray
    from rclpy.serialization import deserialize_message

    from mono3d_ros.bag.writer import typestore

    joints = np.arange(12, dtype=float).reshape(4, 3)
    built = points_to_pose_array(joints, flavor="rosbags")
    received = deserialize_message(bytes(typestore().serialize_cdr(built, built.__msgtype__)), PoseArray)
    np.testing.assert_array_equal(pose_array_to_points(received), joints)
    assert received.poses[0].orientation.w == 1.0


def test_empty_and_bad_input() -> None:
    assert pose_array_to_points(points_to_pose_array(np.zeros((0, 3)))).shape == (0, 3)
    with pytest.raises(ValueError, match="\\(N, 3\\)"):
        points_to_pose_array(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="\\(N, 3\\)"):
        points_to_pose_array(np.array([["a", "b", "c"]]))
    with pytest.raises(ValueError, match="NaN"):
        points_to_pose_array(np.full((1, 3), np.nan))
