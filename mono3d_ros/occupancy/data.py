"""Multi-view training samples: the encoded front view at t plus the rig's other views at t and t+1.

View 0 is always the encoded image (front camera, frame t).  ``cam_to_ref`` maps each view's optical
frame into view 0's optical frame (S4C re-bases poses to frame 0).  Samples come from the driving
simulator's frames (:class:`mono3d_ros.sim.driving.DriveFrame`), rendered in-process or read back from
a cache written by :func:`save_samples`.
"""
from __future__ import annotations

import hashlib
import os
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import torch

from mono3d_ros.errors import UserError

VIEW_ORDER = ("camera", "stereo_right", "side_left", "side_right")


@dataclass
class MultiViewSample:
    """One training/evaluation sample (numpy, compact dtypes)."""

    rgb: np.ndarray             # (V, H, W, 3) uint8
    K: np.ndarray               # (V, 3, 3) float64, pixels
    cam_to_ref: np.ndarray      # (V, 4, 4) float64
    semantic: np.ndarray        # (V, H, W) uint8 true 2-D labels (evaluation and segmenter training only)
    depth: np.ndarray           # (V, H, W) float32 true z-depth, NaN = sky (only for the oracle teacher)
    voxels: np.ndarray | None = None   # (X, Y, Z) uint8 GT of view 0
    fov: np.ndarray | None = None      # (X, Y, Z) bool FOV mask of view 0
    origin: np.ndarray | None = None   # (3,) grid-frame origin of ``voxels`` (follows the camera height)

    @property
    def num_views(self) -> int:
        return int(self.rgb.shape[0])

    def images(self) -> torch.Tensor:
        """(V, 3, H, W) float in [0, 1]."""
        return torch.from_numpy(self.rgb).permute(0, 3, 1, 2).float() / 255.0


def sample_from_frames(frames: Sequence, views: Sequence[str] = VIEW_ORDER, with_voxels: bool = False) -> MultiViewSample:
    """A sample from consecutive simulator frames (first = t): every camera in ``views`` of every frame."""
    ref = frames[0].cameras[views[0]]
    world_to_ref = np.linalg.inv(ref.T_world_cam)
    cams = [f.cameras[v] for f in frames for v in views]
    voxels = fov = origin = None
    if with_voxels:
        if frames[0].voxels is None:
            raise UserError("the first frame of an evaluation sample needs its voxel grid")
        voxels, fov = frames[0].voxels.labels, frames[0].voxels.fov
        origin = np.asarray(frames[0].voxels.origin, dtype=np.float64)
    return MultiViewSample(
        rgb=np.stack([c.rgb for c in cams]),
        K=np.stack([c.camera.K for c in cams]),
        cam_to_ref=np.stack([world_to_ref @ c.T_world_cam for c in cams]),
        semantic=np.stack([c.semantic for c in cams]),
        depth=np.stack([c.depth for c in cams]).astype(np.float32),
        voxels=voxels, fov=fov, origin=origin)


def simulate_samples(preset, frames: int, stride: int = 1, voxel_every: int = 0,
                     progress: bool = True) -> list[MultiViewSample]:
    """Render a drive and pair frames (t, t+1) every ``stride`` frames; voxels every ``voxel_every`` samples."""
    from tqdm import tqdm

    from mono3d_ros.sim.driving import DriveSimulator

    starts = list(range(0, frames - 1, stride))
    with_vox = [voxel_every > 0 and k % voxel_every == 0 for k in range(len(starts))]
    sim = DriveSimulator(preset, frames, voxel_frames=tuple(s for s, v in zip(starts, with_vox) if v))
    samples, cache = [], {}
    for s, v in tqdm(list(zip(starts, with_vox)), desc=f"simulate seed {preset.seed}", disable=not progress):
        pair = [cache.pop(s, None) or sim.frame(s), sim.frame(s + 1)]
        cache = {s + 1: pair[1]}  # reused as the next sample's frame t when stride is 1
        samples.append(sample_from_frames(pair, with_voxels=v))
    return samples


def cached_samples(preset, frames: int, stride: int, voxel_every: int, cache_dir: Path | None,
                   progress: bool = True) -> list[MultiViewSample]:
    """:func:`simulate_samples`, stored in ``cache_dir`` under a name made of every argument."""
    if cache_dir is None:
        return simulate_samples(preset, frames, stride, voxel_every, progress)
    key = "_".join(f"{k}-{v}" for k, v in sorted(preset.to_dict().items()))
    digest = hashlib.sha1(key.encode()).hexdigest()[:12]
    path = Path(cache_dir) / f"drive_{preset.name}_seed{preset.seed}_{digest}_f{frames}_s{stride}_v{voxel_every}.pt"
    if path.is_file():
        return load_samples(path)
    samples = simulate_samples(preset, frames, stride, voxel_every, progress)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_samples(samples, path)
    return samples


def command_line(prog: str, args) -> str:
    """The command that reproduces a run, rebuilt from its parsed options (stored in checkpoints)."""
    parts = [prog]
    for key, value in sorted(vars(args).items()):
        if key.startswith("_") or key == "command" or value is None or value is False:
            continue
        flag = "--" + key.replace("_", "-")
        if value is True:
            parts.append(flag)
        else:
            values = value if isinstance(value, (list, tuple)) else [value]
            parts.append(" ".join([flag, *(shlex.quote(str(v)) for v in values)]))
    return " ".join(parts)


def save_samples(samples: Iterable[MultiViewSample], path: Path) -> None:
    """Write atomically (temporary file, then rename): parallel runs may fill the same cache."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save([s.__dict__ for s in samples], tmp)
    tmp.replace(path)


def load_samples(path: Path) -> list[MultiViewSample]:
    if not Path(path).is_file():
        raise UserError(f"sample cache {path} not found")
    return [MultiViewSample(**d) for d in torch.load(path, weights_only=False)]


__all__ = ["MultiViewSample", "sample_from_frames", "simulate_samples", "save_samples", "load_samples", "VIEW_ORDER"]
