"""Loader for TRI's DGP scene format (DDAD rig): camera images, calibration, LiDAR -> sparse depth.

A DGP scene folder holds ``scene_<hash>.json`` (samples, each a list of datum keys; each datum has a
filename and a sensor-to-world ``pose``), ``calibration/<key>.json`` (parallel lists ``names``,
``intrinsics`` fx fy cx cy skew, ``extrinsics`` sensor-to-vehicle quaternion + translation) and the
sensor files (``rgb/<CAMERA>/<ts>.jpg``, ``point_cloud/LIDAR/<ts>.npz`` with an N x 4 ``data`` array
X Y Z INTENSITY in the LiDAR frame).  Camera axes are x right, y down, z forward (REP-103 optical).

Ground truth depth is made as the DDAD benchmark does: LiDAR points of the same sample are moved into
the camera frame through the calibration extrinsics and z-buffered onto the image (nearest return wins).
The camera's height above the road comes from a RANSAC plane fitted to the LiDAR returns on the road ahead
(:func:`camera_height_from_lidar`), since the calibration only gives it above the vehicle frame's origin.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.errors import UserError


@dataclass(frozen=True)
class DgpSample:
    """One camera frame with its LiDAR return, all in the camera's optical frame."""

    image: np.ndarray          # H x W x 3 uint8 RGB
    camera: PinholeCamera
    lidar_cam: np.ndarray      # N x 3 float64 LiDAR points in the camera frame
    stamp_us: int              # camera timestamp (microseconds, anonymised epoch: only differences matter)
    camera_to_world: np.ndarray  # 4 x 4 camera pose in the scene's world frame

    def sparse_depth(self, max_depth: float = 200.0) -> np.ndarray:
        """H x W float32 z-depth from the LiDAR (0 where no return)."""
        return project_to_depth(self.lidar_cam, self.camera, max_depth=max_depth)


def pose_to_matrix(pose: dict) -> np.ndarray:
    """4 x 4 matrix of a DGP pose ``{"rotation": {qw,qx,qy,qz}, "translation": {x,y,z}}``."""
    q, t = pose["rotation"], pose["translation"]
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat([q["qx"], q["qy"], q["qz"], q["qw"]]).as_matrix()
    T[:3, 3] = [t["x"], t["y"], t["z"]]
    return T


def project_to_depth(points_cam: np.ndarray, camera: PinholeCamera, max_depth: float = 200.0) -> np.ndarray:
    """Z-buffer camera-frame points into an H x W float32 depth image (0 = no point)."""
    pts = points_cam[(points_cam[:, 2] > 0.1) & (points_cam[:, 2] < max_depth)]
    uv, z = camera.project(pts)
    u, v = np.round(uv[:, 0]).astype(np.int64), np.round(uv[:, 1]).astype(np.int64)
    inside = (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
    u, v, z = u[inside], v[inside], z[inside]
    depth = np.full(camera.height * camera.width, np.inf)
    np.minimum.at(depth, v * camera.width + u, z)
    depth[~np.isfinite(depth)] = 0.0
    return depth.reshape(camera.height, camera.width).astype(np.float32)


def camera_height_from_lidar(points_cam: np.ndarray, max_range_m: float = 30.0, half_width_m: float = 8.0,
                             residual_m: float = 0.05) -> float:
    """Distance (m) of the camera centre from the road plane, fitted with RANSAC to camera-frame LiDAR points.

    Candidates: points 2..``max_range_m`` m ahead, within ``half_width_m`` sideways and at least 0.5 m below
    the camera (optical y points down); the plane ``y = a x + b z + c`` is fitted robustly (cars, kerbs and
    trees are outliers), and its distance from the origin is ``c / |(-a, 1, -b)|``.
    """
    from sklearn.linear_model import RANSACRegressor

    x, y, z = points_cam.T
    near = (z > 2.0) & (z < max_range_m) & (np.abs(x) < half_width_m) & (y > 0.5)
    if near.sum() < 50:
        raise UserError(f"only {int(near.sum())} LiDAR points on the road ahead: cannot fit a ground plane")
    fit = RANSACRegressor(residual_threshold=residual_m, random_state=0).fit(
        np.column_stack([x[near], z[near]]), y[near])
    a, b = fit.estimator_.coef_
    return float(fit.estimator_.intercept_ / np.linalg.norm([-a, 1.0, -b]))


def load_dgp_scene(scene_dir: str | Path, camera_name: str = "CAMERA_01",
                   lidar_name: str = "LIDAR") -> list[DgpSample]:
    """All samples of one DGP scene folder that have both ``camera_name`` and ``lidar_name`` data."""
    scene_dir = Path(scene_dir)
    scene_files = sorted(scene_dir.glob("scene_*.json"))
    if not scene_files:
        raise UserError(f"{scene_dir}: no scene_*.json (not a DGP scene folder)")
    try:
        scene = json.loads(scene_files[0].read_text())
        data = {d["key"]: d for d in scene["data"]}
        samples = scene["samples"]
    except (json.JSONDecodeError, KeyError) as exc:
        raise UserError(f"{scene_files[0]}: not a DGP scene file ({exc})") from None
    out = []
    for sample in samples:
        calib = _load_calibration(scene_dir / "calibration" / f"{sample['calibration_key']}.json")
        datums = {data[k]["id"]["name"]: data[k] for k in sample["datum_keys"] if k in data}
        if camera_name not in datums or lidar_name not in datums:
            continue
        out.append(_make_sample(scene_dir, datums[camera_name], datums[lidar_name], calib, camera_name, lidar_name))
    if not out:
        raise UserError(f"{scene_dir}: no sample has both {camera_name} and {lidar_name}")
    return out


def _load_calibration(path: Path) -> dict[str, tuple[dict, np.ndarray]]:
    calib = json.loads(path.read_text())
    return {name: (intr, pose_to_matrix(extr))
            for name, intr, extr in zip(calib["names"], calib["intrinsics"], calib["extrinsics"])}


def _make_sample(scene_dir: Path, cam_datum: dict, lidar_datum: dict, calib: dict, camera_name: str,
                 lidar_name: str) -> DgpSample:
    image_info = cam_datum["datum"]["image"]
    bgr = cv2.imread(str(scene_dir / image_info["filename"]), cv2.IMREAD_COLOR)
    if bgr is None:
        raise UserError(f"{scene_dir / image_info['filename']}: cannot read image")
    intr, cam_to_vehicle = calib[camera_name]
    K = np.array([[intr["fx"], intr["skew"], intr["cx"]], [0, intr["fy"], intr["cy"]], [0, 0, 1]])
    camera = PinholeCamera(K, int(image_info["width"]), int(image_info["height"]))
    lidar_info = lidar_datum["datum"]["point_cloud"]
    points = np.load(scene_dir / lidar_info["filename"], allow_pickle=False)["data"][:, :3]
    _, lidar_to_vehicle = calib[lidar_name]
    lidar_to_cam = np.linalg.inv(cam_to_vehicle) @ lidar_to_vehicle
    points_cam = points @ lidar_to_cam[:3, :3].T + lidar_to_cam[:3, 3]
    stamp_us = int(Path(image_info["filename"]).stem)
    return DgpSample(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), camera, points_cam, stamp_us,
                     pose_to_matrix(image_info["pose"]))
