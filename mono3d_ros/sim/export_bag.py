"""Write simulated drives as rosbag2 MCAP (zstd chunks) with the standard topics of CONVENTIONS.md.

Per frame and camera ``<name>`` (``camera`` = front, frame ``camera_optical_frame``; others
``<name>_optical_frame``): ``/<name>/image_raw`` (rgb8) and ``/<name>/camera_info``.  Ground truth of the
front camera: ``/gt/depth`` (32FC1 z metres, NaN = sky), ``/gt/semantic`` (mono8 SSCBench unified ids),
``/gt/lidar_depth`` (32FC1 sparse, NaN = no return), ``/gt/camera_pose`` (geometry_msgs/PoseStamped,
optical frame -> ``world``; other cameras ``/gt/<name>/camera_pose``) and, on voxel frames, ``/gt/voxels`` (PointCloud2 of occupied voxel centres in
``camera_optical_frame``: ``x y z`` float32, ``label`` uint8; grid of :mod:`mono3d_ros.sim.voxels`).
Messages are rosbags typestore objects built with :mod:`msg_adapters` (flavor ``rosbags``); sim-indoor can
reuse :func:`image_messages` / :func:`pose_message` for its own topics.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from mono3d_ros.bag.writer import BagWriter
from mono3d_ros.camera import PinholeCamera
from mono3d_ros.sim.driving import DriveFrame, DriveSimulator
from mono3d_ros.sim.voxels import VoxelGrid, grid_to_cam, voxel_centres_grid
from msg_adapters.camera_info import camera_to_camera_info
from msg_adapters.factory import make
from msg_adapters.header import make_header
from msg_adapters.image import depth_to_image, numpy_to_image
from msg_adapters.pointcloud2 import numpy_to_pointcloud2

FLAVOR = "rosbags"
VOXEL_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "u1")])


def frame_id(camera_name: str) -> str:
    return f"{camera_name}_optical_frame"


def image_messages(rgb: np.ndarray, camera: PinholeCamera, header: Any) -> tuple[Any, Any]:
    """(Image rgb8, CameraInfo) of one camera."""
    return (numpy_to_image(rgb, "rgb8", header, FLAVOR), camera_to_camera_info(camera, header, FLAVOR))


def pose_message(T: np.ndarray, stamp_ns: int, parent: str = "world") -> Any:
    """geometry_msgs/PoseStamped of the 4x4 transform ``T`` (child -> ``parent``)."""
    x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
    position = make("geometry_msgs/msg/Point", FLAVOR, x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3]))
    orientation = make("geometry_msgs/msg/Quaternion", FLAVOR, x=float(x), y=float(y), z=float(z), w=float(w))
    return make("geometry_msgs/msg/PoseStamped", FLAVOR, header=make_header(stamp_ns, parent, FLAVOR),
                pose=make("geometry_msgs/msg/Pose", FLAVOR, position=position, orientation=orientation))


def voxel_cloud(voxels: VoxelGrid, header: Any) -> Any:
    """PointCloud2 of the occupied voxel centres (camera optical frame) with their labels."""
    occupied = voxels.labels > 0
    centres = grid_to_cam(voxel_centres_grid(voxels.origin)[occupied])
    cloud = np.zeros(len(centres), VOXEL_DTYPE)
    cloud["x"], cloud["y"], cloud["z"] = centres.T.astype(np.float32)
    cloud["label"] = voxels.labels[occupied]
    return numpy_to_pointcloud2(cloud, header, FLAVOR)


class DriveBagWriter:
    """Streams the frames of a drive into a new MCAP bag at ``path``."""

    def __init__(self, sim: DriveSimulator, path: Path) -> None:
        self.sim = sim
        self.bag = BagWriter(path, compress=True)
        self.bag.__enter__()

    def write(self, frame: DriveFrame) -> None:
        stamp = frame.stamp_ns
        for name, cf in frame.cameras.items():
            header = make_header(stamp, frame_id(name), FLAVOR)
            image, info = image_messages(cf.rgb, cf.camera, header)
            self.bag.write(f"/{name}/image_raw", stamp, image)
            self.bag.write(f"/{name}/camera_info", stamp, info)
            pose_topic = "/gt/camera_pose" if name == "camera" else f"/gt/{name}/camera_pose"
            self.bag.write(pose_topic, stamp, pose_message(cf.T_world_cam, stamp))
        front = frame.cameras.get("camera")
        if front is None:
            return
        header = make_header(stamp, frame_id("camera"), FLAVOR)
        self.bag.write("/gt/depth", stamp, depth_to_image(front.depth, header, "32FC1", FLAVOR))
        self.bag.write("/gt/semantic", stamp, numpy_to_image(front.semantic, "mono8", header, FLAVOR))
        if front.lidar_depth is not None:
            self.bag.write("/gt/lidar_depth", stamp, depth_to_image(front.lidar_depth, header, "32FC1", FLAVOR))
        if frame.voxels is not None:
            self.bag.write("/gt/voxels", stamp, voxel_cloud(frame.voxels, header))

    def close(self) -> None:
        self.bag.close()
