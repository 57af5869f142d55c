"""2-D keypoints made like a detector's output from the true 3-D keypoints of the body model.

Pixel = true projection + Gaussian noise (``noise_px`` at 640 px width, scaled with the image width).
Score: around ``score_visible`` when the ray from the camera reaches the joint's surroundings, around
``score_occluded`` when something (furniture, another limb, another person) is hit more than
``occlusion_margin`` in front of the joint; 0 with ``u = v = 0`` for joints outside the image and for random
misses (OpenPose's convention for an undetected joint).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.sim.indoor_config import KeypointConfig
from mono3d_ros.sim.render import RayScene


@dataclass
class Detections:
    """(P, J, 3) u v score as a detector reports them, plus the truth: projections (P, J, 2), visibility (P, J)."""

    keypoints: np.ndarray
    projections: np.ndarray
    visible: np.ndarray


def noise_sigma(cfg: KeypointConfig, camera: PinholeCamera) -> float:
    """Pixel noise std for this image width."""
    return cfg.noise_px * camera.width / 640.0


def detect(points_cam: np.ndarray, camera: PinholeCamera, T_room_cam: np.ndarray, rays: RayScene,
           cfg: KeypointConfig, rng: np.random.Generator) -> Detections:
    """Detections of the keypoints ``points_cam`` (P, J, 3) in the camera frame; ``rays`` holds the room-frame scene."""
    persons, joints, _ = points_cam.shape
    flat = points_cam.reshape(-1, 3)
    uv, z = camera.project(flat)
    distance = np.linalg.norm(flat, axis=1)
    dirs_room = (flat / distance[:, None]) @ T_room_cam[:3, :3].T
    hits = rays.cast(T_room_cam[:3, 3], dirs_room)
    visible = ~(hits.t < distance - cfg.occlusion_margin)
    in_image = (z > 0) & (uv[:, 0] >= -0.5) & (uv[:, 0] <= camera.width - 0.5) & (uv[:, 1] >= -0.5) \
        & (uv[:, 1] <= camera.height - 0.5)
    sigma = noise_sigma(cfg, camera)
    noisy = uv + rng.normal(0.0, sigma, uv.shape)
    mean = np.where(visible, cfg.score_visible, cfg.score_occluded)
    score = np.clip(mean + rng.normal(0.0, cfg.score_jitter, len(flat)), 0.05, 1.0)
    missed = rng.random(len(flat)) < cfg.miss_rate
    detected = in_image & ~missed
    keypoints = np.zeros((len(flat), 3), np.float32)
    keypoints[detected, :2] = noisy[detected]
    keypoints[detected, 2] = score[detected]
    return Detections(keypoints.reshape(persons, joints, 3), uv.reshape(persons, joints, 2),
                      (visible & in_image).reshape(persons, joints))
