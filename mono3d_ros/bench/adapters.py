"""``mono3d bench adapters``: latency of the message adapters at camera resolution, for both flavors.

Each case converts what a node sees or publishes per frame (an image, a depth map, a JPEG, a voxel
cloud, a body-mesh marker) and reports the median and 90th percentile wall time over ``--repeats`` runs.
"""
from __future__ import annotations

import argparse
import time
from typing import Any, Callable

import numpy as np

from mono3d_ros.bench.report import add_json_argument, emit
from mono3d_ros.camera import PinholeCamera
from msg_adapters.camera_info import camera_info_to_camera, camera_to_camera_info
from msg_adapters.compressed import compressed_to_rgb8, numpy_to_compressed
from msg_adapters.image import depth_to_image, image_to_depth, image_to_rgb8, numpy_to_image
from msg_adapters.markers import triangle_list_marker
from msg_adapters.pointcloud2 import pointcloud2_to_xyz, xyz_to_pointcloud2

FLAVORS = ("rclpy", "rosbags")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--width", type=int, default=640, help="image width in pixels")
    parser.add_argument("--height", type=int, default=192, help="image height in pixels")
    parser.add_argument("--points", type=int, default=50_000, help="points in the voxel cloud case")
    parser.add_argument("--faces", type=int, default=13_776, help="triangles in the body-mesh marker case")
    parser.add_argument("--repeats", type=int, default=30, help="timed runs per case")
    add_json_argument(parser)


def run(args: argparse.Namespace) -> int:
    rows, flat = [], {}
    for flavor in FLAVORS:
        for name, convert in cases(args, flavor).items():
            times_ms = timed(convert, args.repeats)
            median, p90 = float(np.median(times_ms)), float(np.percentile(times_ms, 90))
            rows.append({"case": name, "flavor": flavor, "median_ms": median, "p90_ms": p90})
            flat[f"{name}_{flavor}_latency_ms_median"] = median
            flat[f"{name}_{flavor}_latency_ms_p90"] = p90
    flat.update({"image_width_px": args.width, "image_height_px": args.height, "cloud_points": args.points,
                 "mesh_faces": args.faces, "repeats": args.repeats})
    title = (f"adapter latency, {args.width}x{args.height} images, {args.points} cloud points, "
             f"{args.faces} mesh faces, {args.repeats} runs")
    emit(rows, flat, args.json, title)
    return 0


def cases(args: argparse.Namespace, flavor: str) -> dict[str, Callable[[], Any]]:
    """The conversions to time, on random data of the requested sizes."""
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (args.height, args.width, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 80.0, (args.height, args.width)).astype(np.float32)
    bgr_msg = numpy_to_image(np.ascontiguousarray(rgb[..., ::-1]), "bgr8", flavor=flavor)
    depth_msg = depth_to_image(depth, flavor=flavor)
    jpeg_msg = numpy_to_compressed(rgb, "rgb8", codec="jpeg", flavor=flavor)
    info_msg = camera_to_camera_info(PinholeCamera.from_fov(args.width, args.height, 0.8 * args.width),
                                     flavor=flavor)
    xyz = rng.normal(size=(args.points, 3)).astype(np.float32)
    labels = rng.integers(0, 16, args.points).astype(np.uint8)
    density = rng.random(args.points).astype(np.float32)
    cloud_msg = xyz_to_pointcloud2(xyz, flavor=flavor)
    vertices = rng.normal(size=(args.faces // 2 + 3, 3))
    faces = rng.integers(0, len(vertices), (args.faces, 3))
    colors = rng.random((len(vertices), 3))
    return {
        "rgb8_to_msg": lambda: numpy_to_image(rgb, "rgb8", flavor=flavor),
        "bgr8_msg_to_rgb": lambda: image_to_rgb8(bgr_msg),
        "depth_to_32fc1_msg": lambda: depth_to_image(depth, flavor=flavor),
        "32fc1_msg_to_depth": lambda: image_to_depth(depth_msg),
        "jpeg_msg_to_rgb": lambda: compressed_to_rgb8(jpeg_msg),
        "camera_info_to_half_size": lambda: camera_info_to_camera(info_msg, args.width // 2, args.height // 2),
        "voxels_to_cloud_msg": lambda: xyz_to_pointcloud2(xyz, flavor=flavor, label=labels, density=density),
        "cloud_msg_to_xyz": lambda: pointcloud2_to_xyz(cloud_msg),
        "mesh_to_triangle_marker": lambda: triangle_list_marker(vertices, faces, colors, flavor=flavor),
    }


def timed(function: Callable[[], Any], repeats: int) -> np.ndarray:
    """Wall milliseconds of ``repeats`` calls after one warm-up call."""
    function()
    times = []
    for _ in range(max(repeats, 1)):
        start = time.perf_counter()
        function()
        times.append((time.perf_counter() - start) * 1e3)
    return np.asarray(times)
