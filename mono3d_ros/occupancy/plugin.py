"""The occupancy_node's algorithm (plug-in contract of :mod:`mono3d_ros.nodes.base`).

``make(params)`` builds it from the node's parameters: ``checkpoint`` ('' = the shipped model),
``grid_min`` / ``grid_shape`` / ``voxel_size`` (a grid in camera axes: x right, y down, z forward, corner
at ``grid_min`` for a camera 1.65 m above the road), ``camera_height`` (m; the grid moves down by whole
voxels for a higher camera so the road stays in the same layer, as the simulator's ground truth),
``density_threshold`` (< 0 = the threshold chosen on validation at training), ``use_semantic_input``
(fuse the node's ``semantic`` input when the frame carries one) and ``warm_up`` (two blank predictions
at start, so that the first frames are not slow).
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from mono3d_ros.nodes.contract import Frame, OccupancyResult
from mono3d_ros.occupancy.grid import REFERENCE_CAMERA_HEIGHT, GridSpec, height_shift
from mono3d_ros.occupancy.predictor import DEFAULT_WEIGHTS, OccupancyPredictor


class OccupancyAlgorithm:
    """Image (+ optional class ids) -> :class:`~mono3d_ros.nodes.contract.OccupancyResult`."""

    loaded = True

    def __init__(self, predictor: OccupancyPredictor, use_semantic_input: bool = True) -> None:
        self.predictor = predictor
        self.use_semantic_input = use_semantic_input
        self._last_ms = float("nan")
        self.warm_up_ms: list[float] = []

    def process(self, frame: Frame) -> OccupancyResult:
        semantic = frame.extras.get("semantic") if self.use_semantic_input else None
        t0 = time.perf_counter()
        res = self.predictor.predict(frame.image, frame.camera, semantic)
        self._last_ms = 1000.0 * (time.perf_counter() - t0)
        spec = res.spec
        origin = tuple(float(o + 0.5 * spec.voxel_size) for o in spec.origin)
        return OccupancyResult(res.labels, origin, spec.voxel_size, res.occupied_centres, res.occupied_labels,
                               res.occupied_density)

    def diagnostics(self) -> Mapping[str, Any]:
        return {"grid_ms_last": self._last_ms, "density_threshold": self.predictor.threshold,
                "warm_up_ms": " ".join(f"{t:.0f}" for t in self.warm_up_ms)}


def make(params: Mapping[str, Any]) -> OccupancyAlgorithm:
    """Factory for the node (``algorithm:=mono3d_ros.occupancy.plugin:make``)."""
    path = Path(params.get("checkpoint") or DEFAULT_WEIGHTS)
    threshold = float(params.get("density_threshold", -1.0))
    voxel = float(params.get("voxel_size", 0.2))
    x, y, z = (float(v) for v in params.get("grid_min", (-25.6, -4.4, 0.0)))
    shift = height_shift(float(params.get("camera_height", REFERENCE_CAMERA_HEIGHT)), voxel)
    spec = GridSpec(origin=(x, y + shift, z),  # camera y points down: a higher camera moves the grid down
                    voxel_size=voxel, shape=tuple(int(v) for v in params.get("grid_shape", (256, 32, 256))),
                    grid_to_camera=np.eye(4))
    predictor = OccupancyPredictor.from_checkpoint(path, None if threshold < 0 else threshold, spec)
    algorithm = OccupancyAlgorithm(predictor, bool(params.get("use_semantic_input", True)))
    if params.get("warm_up", True):
        algorithm.warm_up_ms = predictor.warm_up()
    return algorithm


__all__ = ["OccupancyAlgorithm", "make"]
