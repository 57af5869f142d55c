"""The depth_tta_node's algorithm: node parameters -> :class:`~mono3d_ros.depth.tta.DepthTTA` (no rclpy).

``make_algorithm(params)`` is the node's factory (also usable as the ``algorithm`` plug-in parameter
``mono3d_ros.depth.node_algorithm:make_algorithm``).  The depth is published at the input image's resolution
with the input camera (NaN outside the scale-alignment crop), so ``~/camera_info`` equals the input's.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from mono3d_ros.depth.checkpoint import load_checkpoint
from mono3d_ros.depth.tta import DepthTTA, TTAConfig
from mono3d_ros.errors import UserError
from mono3d_ros.nodes.contract import DepthResult, Frame

WEIGHTS = Path(__file__).resolve().parent.parent / "weights"
DEFAULT_SUP = WEIGHTS / "depth_sup_lite.pt"
DEFAULT_SELFSUP = WEIGHTS / "depth_selfsup_lite.pt"


def config_from_params(params: Mapping[str, Any]) -> TTAConfig:
    mode = str(params.get("frame_mode", "pair"))
    if mode not in ("pair", "delayed"):
        raise UserError(f"frame_mode must be 'pair' or 'delayed', got {mode!r}")
    align = bool(params.get("scale_alignment", True))
    return TTAConfig(adapt=bool(params.get("adapt", True)), focal_alignment=align, height_alignment=align,
                     camera_height_m=float(params.get("camera_height", 1.65)),
                     lr=float(params.get("learning_rate", 1e-5)), steps=int(params.get("steps_per_frame", 1)),
                     ema_decay=float(params.get("ema_decay", 0.99)),
                     consistency_threshold=float(params.get("consistency_threshold", 0.4)),
                     bn_stats=str(params.get("bn_stats", TTAConfig.bn_stats)),
                     bn_momentum=float(params.get("bn_momentum", TTAConfig.bn_momentum)),
                     bn_source_prior=float(params.get("bn_source_prior", TTAConfig.bn_source_prior)),
                     delayed=mode == "delayed", device=str(params.get("device", "cpu")))


class DepthTTAAlgorithm:
    def __init__(self, tta: DepthTTA, save_path: str | Path, publish_points: bool) -> None:
        self.tta, self.save_path, self.publish_points = tta, Path(save_path), publish_points
        self.last_stats: dict = {}
        self.pair_resets = 0

    def process(self, frame: Frame) -> DepthResult | None:
        result = self.tta.process(frame.image, frame.camera, frame.stamp_ns)
        if result is None:
            return None
        self.last_stats = result.stats
        self.pair_resets += "pair_reset" in result.stats
        points = None
        if self.publish_points:
            xyz = result.camera.backproject(np.nan_to_num(result.depth, nan=0.0)).reshape(-1, 3)
            points = xyz[np.isfinite(result.depth).ravel()].astype(np.float32)
        guard = [f"divergence guard: {what} weights rolled back to {result.stats[key]}"
                 for key, what in (("selfsup_rolled_back", "self-supervised"), ("rolled_back", "depth"))
                 if key in result.stats]
        return DepthResult(result.depth, result.camera, points, tuple(guard))

    def diagnostics(self) -> Mapping[str, Any]:
        s = self.last_stats
        out = {"tta_time_ms": s.get("time_ms", float("nan")), "frames_adapted": self.tta.frames_adapted,
               "rollbacks": self.tta.rollbacks, "pair_resets": self.pair_resets}
        for key in ("loss_sup", "loss_selfsup", "mask_selfsup", "mask_reg", "rolled_back", "pair_reset"):
            if key in s:
                out[key] = s[key]
        return out

    def reset(self) -> str:
        self.tta.reset()
        return "depth weights back to the source checkpoint"

    def save(self) -> str:
        self.tta.save(self.save_path)
        return f"adapted depth weights written to {self.save_path}"


def make_algorithm(params: Mapping[str, Any]) -> DepthTTAAlgorithm:
    config = config_from_params(params)
    sup = load_checkpoint(params.get("checkpoint") or DEFAULT_SUP)
    needs_selfsup = config.adapt
    selfsup = load_checkpoint(params.get("selfsup_checkpoint") or DEFAULT_SELFSUP) if needs_selfsup else None
    tta = DepthTTA(config, sup, selfsup)
    if params.get("adapted_weights"):
        tta.load(params["adapted_weights"])
    return DepthTTAAlgorithm(tta, params.get("save_path") or "adapted_depth.pt", bool(params.get("publish_points")))
