"""Stand-in algorithms that the node integration tests plug in with ``-p algorithm:=test_nodes_plugins:<name>``.

They exercise the plug-in contract of :mod:`mono3d_ros.nodes.base` (the real algorithms come from the
depth, occupancy and mocap areas): the node's own conversions and publishing run on what they return.
"""
from __future__ import annotations

import time
from typing import Any, Mapping

import numpy as np

from mono3d_ros.nodes.contract import Algorithm, DepthResult, Frame


class ConstantDepth:
    """Depth = mean image brightness / 100 + 1 m everywhere (so tests can tell frames apart)."""

    def __init__(self, delay_s: float = 0.0) -> None:
        self.delay_s = delay_s
        self.frames = 0

    def process(self, frame: Frame) -> DepthResult:
        time.sleep(self.delay_s)
        self.frames += 1
        value = np.float32(frame.image.mean() / 100.0 + 1.0)
        return DepthResult(np.full(frame.image.shape[:2], value, np.float32), frame.camera)

    def diagnostics(self) -> Mapping[str, Any]:
        return {"plugin_frames": self.frames}

    def reset(self) -> str:
        self.frames = 0
        return "counter reset"


def constant_depth(params: Mapping[str, Any]) -> ConstantDepth:
    return ConstantDepth()


def slow_constant_depth(params: Mapping[str, Any]) -> ConstantDepth:
    return ConstantDepth(delay_s=0.25)


def failing_to_load(params: Mapping[str, Any]) -> ConstantDepth:
    raise FileNotFoundError(f"checkpoint {params['checkpoint']!r} not found")


def test_plugins_follow_the_algorithm_protocol():
    from mono3d_ros.camera import PinholeCamera

    algo = constant_depth({})
    assert isinstance(algo, Algorithm)
    frame = Frame(np.full((4, 6, 3), 100, np.uint8), PinholeCamera.from_fov(6, 4, 5.0), 1, "f")
    assert np.all(algo.process(frame).depth == 2.0) and algo.diagnostics() == {"plugin_frames": 1}
