"""Fast stand-in algorithms for the bad-input tests (``-p algorithm:=test_nodes_badinput_plugins:<name>``):
results shaped like the real occupancy and mocap algorithms' and derived from the frame, so a test can
tell which input frame an output came from; the nodes' own checks, conversions and publishing run on them."""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from mono3d_ros.nodes.contract import Algorithm, Frame, Mesh, MocapResult, OccupancyResult


class TinyOccupancy:
    """A 4 x 2 x 4 grid whose voxel (0, 0, 0) holds class ``1 + mean brightness // 10``."""

    frames = 0

    def process(self, frame: Frame) -> OccupancyResult:
        self.frames += 1
        grid = np.zeros((4, 2, 4), np.uint8)
        grid[0, 0, 0] = 1 + int(frame.image.mean()) // 10
        centres = np.array([[0.0, 0.0, 1.0]], np.float32)
        return OccupancyResult(grid, (0.0, 0.0, 1.0), 0.5, centres, grid[grid > 0], np.ones(1, np.float32))

    def diagnostics(self) -> Mapping[str, Any]:
        return {"plugin_frames": self.frames}


class KeypointBodies:
    """One tetrahedron "body" per person, placed 2 m in front at the person's first keypoint (u, v)."""

    frames = 0
    TETRA = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], np.float32)

    def process(self, frame: Frame) -> MocapResult:
        self.frames += 1
        keypoints = frame.extras["keypoints"]
        bodies, joints = [], []
        for person in keypoints:
            centre = np.array([person[0, 0] / 100.0, person[0, 1] / 100.0, 2.0], np.float32)
            bodies.append(Mesh(self.TETRA + centre, np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])))
            joints.append(centre[None, :])
        return MocapResult(bodies, joints, contacts=np.zeros((1, 3), np.float32))

    def diagnostics(self) -> Mapping[str, Any]:
        return {"plugin_frames": self.frames}


def tiny_occupancy(params: Mapping[str, Any]) -> TinyOccupancy:
    return TinyOccupancy()


def keypoint_bodies(params: Mapping[str, Any]) -> KeypointBodies:
    return KeypointBodies()


def test_stand_ins_follow_the_algorithm_protocol():
    from mono3d_ros.camera import PinholeCamera

    camera = PinholeCamera.from_fov(6, 4, 5.0)
    frame = Frame(np.full((4, 6, 3), 100, np.uint8), camera, 1, "f",
                  {"keypoints": np.full((2, 17, 3), 50.0, np.float32)})
    occupancy, bodies = tiny_occupancy({}), keypoint_bodies({})
    assert isinstance(occupancy, Algorithm) and isinstance(bodies, Algorithm)
    assert occupancy.process(frame).labels.tolist() == [11]
    result = bodies.process(frame)
    assert len(result.bodies) == 2 and result.joints[0].tolist() == [[0.5, 0.5, 2.0]]
