"""mono3d_ros: monocular 3D perception for ROS 2 (depth TTA, semantic occupancy, MoCap with scene deformation).

Algorithms live in ``depth``, ``occupancy``, ``mocap`` and ``sim`` and never import rclpy; ``nodes`` are thin
rclpy shells; ``bag`` replays and records rosbag2 files; ``cli`` is the ``mono3d`` command.
"""
from pathlib import Path

__version__ = "0.1.0"

PACKAGE_ROOT = Path(__file__).resolve().parent
"""Folder of the installed package (weights live under it)."""
