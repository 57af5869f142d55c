"""The vehicle sensor rig: front camera, stereo partner, left/right side cameras and a 64-beam LiDAR.

Vehicle frame: x forward, y left, z up, origin on the road under the front camera.  Camera frames are
optical (x right, y down, z forward).  Names follow CONVENTIONS.md topics: ``camera`` (front, KITTI
image_02), ``stereo_right`` (image_03, ``stereo_baseline`` to the right), ``side_left`` / ``side_right``
(image_04 / image_05, yawed by ±``side_yaw_deg``, 0.5 m to the side).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.sim.mesh import pose
from mono3d_ros.sim.presets import DrivePreset

CAMERA_NAMES = ("camera", "stereo_right", "side_left", "side_right")
KITTI_IMAGE_DIRS = {"camera": "image_02", "stereo_right": "image_03", "side_left": "image_04",
                    "side_right": "image_05"}
# optical axes expressed in a forward-looking body frame (x fwd, y left, z up)
R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class RigCamera:
    name: str
    camera: PinholeCamera
    T_vehicle_cam: np.ndarray  # optical frame -> vehicle frame


def optical_pose(x: float, y: float, z: float, yaw: float, pitch: float) -> np.ndarray:
    """4x4 optical-frame pose in the vehicle frame; ``pitch`` > 0 tilts the view down."""
    T = pose(x, y, z, yaw=yaw, pitch=pitch)
    T[:3, :3] = T[:3, :3] @ R_BODY_OPTICAL
    return T


def make_rig(preset: DrivePreset, names: tuple[str, ...] = CAMERA_NAMES) -> list[RigCamera]:
    h, pitch = preset.camera_height, np.radians(preset.pitch_deg)
    yaw = np.radians(preset.side_yaw_deg)
    mounts = {
        "camera": (0.0, 0.0, h, 0.0),
        "stereo_right": (0.0, -preset.stereo_baseline, h, 0.0),
        "side_left": (0.0, 0.5, h, yaw),
        "side_right": (0.0, -0.5, h, -yaw),
    }
    return [RigCamera(n, preset.camera(), optical_pose(*mounts[n][:3], mounts[n][3], pitch)) for n in names]


def lidar_pose(preset: DrivePreset) -> np.ndarray:
    """LiDAR frame (x fwd, y left, z up) in the vehicle frame: 0.27 m behind, 0.08 m above the front camera."""
    return pose(-0.27, 0.0, preset.camera_height + 0.08)
