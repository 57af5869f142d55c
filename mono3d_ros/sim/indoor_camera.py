"""The static indoor camera: Kinect-One-like colour intrinsics and a look-at pose in the room."""
from __future__ import annotations

import numpy as np

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.sim.indoor_config import CameraConfig

KINECT_WIDTH, KINECT_HEIGHT = 1920, 1080
KINECT_CX, KINECT_CY = 951.30, 536.77  # PROX's colour camera


def intrinsics(cfg: CameraConfig) -> PinholeCamera:
    """The Kinect colour camera scaled to ``cfg.width`` (square pixels kept), cropped/padded to ``cfg.height``."""
    s = cfg.width / KINECT_WIDTH
    cx = (KINECT_CX + 0.5) * s - 0.5
    cy = (cfg.height - 1) / 2.0 + (KINECT_CY - (KINECT_HEIGHT - 1) / 2.0) * s
    K = np.array([[cfg.fx_full * s, 0.0, cx], [0.0, cfg.fy_full * s, cy], [0.0, 0.0, 1.0]])
    return PinholeCamera(K, cfg.width, cfg.height)


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """4x4 camera-to-room transform of an optical frame (x right, y down, z forward) at ``eye`` facing ``target``
    (room z up)."""
    z = np.asarray(target, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-6:
        raise ValueError("camera cannot look straight up or down")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = eye
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    inv = np.eye(4)
    inv[:3, :3] = T[:3, :3].T
    inv[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return inv

