"""PNG previews for reports: input image, colourised depth, voxel bird's-eye view, joints over the image.

Each ``save_*`` writes one PNG and returns its file name (for a Markdown link next to it).
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the non-interactive backend)
import numpy as np  # noqa: E402

from mono3d_ros.camera import PinholeCamera  # noqa: E402
from mono3d_ros.labels import SSC_PALETTE  # noqa: E402


def save_image(path: Path, rgb: np.ndarray) -> str:
    plt.imsave(path, np.ascontiguousarray(rgb))
    return path.name


def save_depth(path: Path, depth: np.ndarray) -> str:
    """Inverse depth through a colour map (near = bright), invalid (NaN) pixels black."""
    valid = np.isfinite(depth) & (depth > 0)
    inverse = np.zeros_like(depth, dtype=np.float64)
    inverse[valid] = 1.0 / depth[valid]
    top = np.percentile(inverse[valid], 95) if valid.any() else 1.0
    rgb = plt.get_cmap("magma")(np.clip(inverse / max(top, 1e-9), 0, 1))[..., :3]
    rgb[~valid] = 0
    plt.imsave(path, (rgb * 255).astype(np.uint8))
    return path.name


def save_voxel_bev(path: Path, voxels: np.ndarray) -> str:
    """Occupied voxels seen from above (x right, z forward), coloured by class."""
    fig, ax = plt.subplots(figsize=(5, 5), dpi=100)
    if len(voxels):
        labels = np.clip(voxels["label"].astype(int), 0, len(SSC_PALETTE) - 1)
        ax.scatter(voxels["x"], voxels["z"], c=SSC_PALETTE[labels] / 255.0, s=2, marker="s", linewidths=0)
    ax.set_xlabel("x (m, right)")
    ax.set_ylabel("z (m, forward)")
    ax.set_aspect("equal")
    ax.set_title(f"{len(voxels)} occupied voxels")
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path.name


def save_joint_overlay(path: Path, rgb: np.ndarray, joints: np.ndarray, camera: PinholeCamera) -> str:
    """Camera-frame joints (N, 3) projected onto the image."""
    zoom = max(1.0, 640 / rgb.shape[1])  # small sample images: enlarge so the joints stay readable
    fig, ax = plt.subplots(figsize=(zoom * rgb.shape[1] / 100, zoom * rgb.shape[0] / 100), dpi=100)
    ax.imshow(rgb)
    in_front = joints[:, 2] > 0 if len(joints) else np.zeros(0, bool)
    if in_front.any():
        uv, _ = camera.project(joints[in_front])
        ax.scatter(uv[:, 0], uv[:, 1], s=12, c="#40e0ff", edgecolors="black", linewidths=0.5)
    ax.set_axis_off()
    fig.savefig(path, bbox_inches="tight", pad_inches=0)
    plt.close(fig)
    return path.name
