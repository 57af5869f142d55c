"""3-D points (e.g. body joints) <-> geometry_msgs/PoseArray: positions with identity orientations."""
from __future__ import annotations

from typing import Any

import numpy as np

from msg_adapters.factory import make, make_many
from msg_adapters.header import convert_header
from msg_adapters.markers import finite_xyz


def points_to_pose_array(points: np.ndarray, header: Any | None = None, flavor: str = "rclpy") -> Any:
    """PoseArray with one pose per row of ``points`` (N, 3), orientation the identity quaternion."""
    points = finite_xyz(points)
    positions = make_many("geometry_msgs/msg/Point", flavor, x=points[:, 0], y=points[:, 1], z=points[:, 2])
    poses = [make("geometry_msgs/msg/Pose", flavor, position=position,
                  orientation=make("geometry_msgs/msg/Quaternion", flavor, w=1.0)) for position in positions]
    return make("geometry_msgs/msg/PoseArray", flavor, header=convert_header(header, flavor), poses=poses)


def pose_array_to_points(msg: Any) -> np.ndarray:
    """(N, 3) float64 positions of a PoseArray (orientations are ignored)."""
    return np.array([(p.position.x, p.position.y, p.position.z) for p in msg.poses], np.float64).reshape(-1, 3)
