"""Short motions in a room: keyframed joint rotations and root paths, rested on the furniture frame by frame.

``sit`` (sofa by default): stand in front of it, crouch, sit down, rest.  ``lie`` (bed): stand at its side,
sit on the edge, lie back with the head towards the headboard.  ``lean`` (table): bend over the table until
the hands rest on it.  ``walk``: cross the room towards the camera.  Keyframes are interpolated with a
smoothstep; the pelvis height of every frame comes from :mod:`mono3d_ros.sim.indoor_settle`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from mono3d_ros.body import JOINTS
from mono3d_ros.sim import indoor_poses as poses
from mono3d_ros.sim.indoor_config import MOTIONS, DeformConfig, MotionConfig
from mono3d_ros.sim.indoor_deform import SoftFurniture
from mono3d_ros.sim.indoor_people import PosedBody, Poser, body_rotation
from mono3d_ros.sim.indoor_scene import Furniture, IndoorScene
from mono3d_ros.sim.indoor_settle import fit_blend, settle_height, supports_of

_MAX_LIFT = 0.15  # metres
_FEET_SETBACK = 0.12  # standing before sitting, the feet are this much further out than when seated
_KNEE_CLEARANCE = 0.14  # seated knee joints this far beyond the front edge: calves and heels hang free of it

DEFAULT_TARGET = {"sit": "sofa", "lie": "bed", "lean": "table", "walk": "sofa"}
TARGETS = {"sit": ("sofa", "beanbag", "bed"), "lie": ("bed",), "lean": ("table",), "walk": ("sofa",)}


@dataclass(frozen=True)
class Keyframe:
    t: float  # in [0, 1] of the sequence
    xy: np.ndarray  # pelvis position on the floor plane
    yaw: float  # facing direction angle
    tilt: float  # pitch about the body's left-right axis
    pose: np.ndarray  # (19, 3) joint axis-angles


def _yaw(direction: np.ndarray) -> float:
    return float(np.arctan2(direction[1], direction[0]))


def _smoothstep(x: float) -> float:
    return x * x * (3.0 - 2.0 * x)


def interpolate(keys: list[Keyframe], t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(room rotation (3, 3), pelvis xy, pose) at time ``t`` in [0, 1]."""
    if t <= keys[0].t:
        a = b = keys[0]
        w = 0.0
    else:
        i = max(k for k in range(len(keys)) if keys[k].t <= t)
        a, b = keys[i], keys[min(i + 1, len(keys) - 1)]
        w = 0.0 if b.t <= a.t else _smoothstep(min(1.0, (t - a.t) / (b.t - a.t)))
    rotations = Rotation.from_matrix([body_rotation(a.yaw, a.tilt), body_rotation(b.yaw, b.tilt)])
    R = Slerp([0.0, 1.0], rotations)([w]).as_matrix()[0]
    return R, (1 - w) * a.xy + w * b.xy, poses.blend(a.pose, b.pose, w)


def _along(item: Furniture) -> tuple[np.ndarray, float]:
    """(facing, half extent of the footprint along the facing)."""
    facing = item.facing / np.linalg.norm(item.facing)
    half = 0.5 * np.abs((item.footprint[1] - item.footprint[0]) @ facing)
    return facing, float(half)


class MotionBuilder:
    """Builds the posed body of every frame of one motion for one person."""

    def __init__(self, scene: IndoorScene, room: tuple[float, float], poser: Poser, betas: np.ndarray,
                 cfg: MotionConfig, rng: np.random.Generator) -> None:
        if cfg.motion not in MOTIONS:
            raise ValueError(f"unknown motion {cfg.motion!r}; expected one of {MOTIONS}")
        if cfg.target is not None and cfg.target not in TARGETS[cfg.motion]:
            raise ValueError(f"motion {cfg.motion} cannot use {cfg.target!r}; choose from {TARGETS[cfg.motion]}")
        self.scene, self.room, self.poser, self.betas, self.cfg, self.rng = scene, room, poser, betas, cfg, rng
        self.supports = supports_of(scene.furniture, room, cfg.sink)
        self.soft = SoftFurniture(scene, DeformConfig())

    def _rest(self, R: np.ndarray, xy: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """Body vertices for rotation ``R`` and pose at pelvis (xy, 0)."""
        return self.poser.pose(self.betas, R, np.array([xy[0], xy[1], 0.0]), pose).vertices

    def body(self, R: np.ndarray, xy: np.ndarray, pose: np.ndarray) -> PosedBody:
        """The posed body rested on its supports, lifted (by at most ``_MAX_LIFT``) where some part of it would
        press deeper than twice the sink into soft furniture (a knee over a seat's edge while sitting down)."""
        body = self.poser.pose(self.betas, R, np.array([xy[0], xy[1], 0.0]), pose)
        body = body.lifted(settle_height(body.vertices, self.supports))
        lifted = 0.0
        for _ in range(4):
            depth, _ = self.soft.penetration(self.scene.vertices, body.vertices)
            excess = min(float(depth.max()) - 2.0 * self.cfg.sink, _MAX_LIFT - lifted)
            if excess <= 1e-3:
                break
            body, lifted = body.lifted(excess), lifted + excess
        return body

    def _support_index(self, item: Furniture) -> int:
        return 1 + [f for f in self.scene.furniture if f.name != "shelf"].index(item)

    def frames(self, walk_offset: float = 0.0) -> list[PosedBody]:
        """The rested body of every frame (``walk_offset``: sideways shift of a walking path, metres)."""
        n = self.cfg.frames
        times = np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(1)
        if self.cfg.motion == "walk":
            return self._walk(times, walk_offset)
        target = self.scene.get(self.cfg.target or DEFAULT_TARGET[self.cfg.motion])
        keys = {"sit": self._sit_keys, "lie": self._lie_keys, "lean": self._lean_keys}[self.cfg.motion](target)
        return [self.body(*interpolate(keys, float(t))) for t in times]

    def _hold(self) -> float:
        return 1.0 - float(np.clip(self.cfg.settle_fraction, 0.0, 0.8))

    def _sit_keys(self, seat: Furniture) -> list[Keyframe]:
        facing, half = _along(seat)
        side = np.array([-facing[1], facing[0]])
        lateral = 0.5 * abs((seat.footprint[1] - seat.footprint[0]) @ side) - 0.35
        offset = side * self.rng.uniform(-1, 1) * max(0.0, lateral)
        yaw = _yaw(facing)
        seat_xy = seat.centre + facing * (half - self._reach(body_rotation(yaw), "knee") + _KNEE_CLEARANCE) + offset
        return self._sit_down(seat, seat_xy, yaw, 0.0, self._hold())

    def _reach(self, R: np.ndarray, joint: str, pose: np.ndarray | None = None) -> np.ndarray | float:
        """Mean xy offset of the left/right ``joint`` from the pelvis in ``pose`` (default: seated); for ``knee``
        its length along the facing direction of ``R`` (the thigh length when seated)."""
        pose = poses.seated(recline=self.cfg.recline) if pose is None else pose
        joints = self.poser.pose(self.betas, R, np.zeros(3), pose).joints
        offset = joints[[JOINTS.index(f"left_{joint}"), JOINTS.index(f"right_{joint}")], :2].mean(axis=0)
        return float(offset @ (R @ [0.0, 0.0, 1.0])[:2]) if joint == "knee" else offset

    def _sit_down(self, seat: Furniture, seat_xy: np.ndarray, yaw: float, t0: float, t1: float) -> list[Keyframe]:
        """Stand, crouch and sit on ``seat`` with the pelvis ending at ``seat_xy``; the feet stay planted in front
        of the seat until the last step."""
        R = body_rotation(yaw)
        knee = fit_blend(lambda w: self._rest(R, seat_xy, poses.seated(1.57 - 0.9 * w, self.cfg.recline)),
                         self.supports, self._support_index(seat))
        final = poses.seated(1.57 - 0.9 * knee, self.cfg.recline)
        feet = seat_xy + self._reach(R, "ankle", final) + (R @ [0.0, 0.0, 1.0])[:2] * _FEET_SETBACK
        stages = ((0.0, poses.stand()), (0.3, poses.crouch(0.3)), (0.65, poses.crouch(1.0)))
        keys = [Keyframe(t0 + f * (t1 - t0), feet - self._reach(R, "ankle", p), yaw, 0.0, p) for f, p in stages]
        return keys + [Keyframe(t1, seat_xy, yaw, 0.0, final)]

    def _lie_keys(self, bed: Furniture) -> list[Keyframe]:
        room_centre = 0.5 * np.array(self.room)
        out = np.array([np.sign(room_centre[0] - bed.centre[0]) or 1.0, 0.0])
        half_width = 0.5 * abs((bed.footprint[1] - bed.footprint[0]) @ out)
        head_end = bed.centre - bed.facing * 0.5 * abs((bed.footprint[1] - bed.footprint[0]) @ bed.facing)
        lie_xy = head_end + bed.facing * 0.95
        end, yaw_out, yaw_lie = self._hold(), _yaw(out), _yaw(bed.facing)
        reach = self._reach(body_rotation(yaw_out), "knee")
        sit_xy = bed.centre + out * (half_width - reach + _KNEE_CLEARANCE) + bed.facing * 0.1
        return self._sit_down(bed, sit_xy, yaw_out, 0.0, 0.4 * end) + [
            Keyframe(0.7 * end, 0.5 * (sit_xy + lie_xy), _yaw(out + bed.facing), -0.9,
                     poses.seated(knee=1.0, recline=0.3)),
            Keyframe(end, lie_xy, yaw_lie, -np.pi / 2, poses.lying())]

    def _lean_keys(self, table: Furniture) -> list[Keyframe]:
        facing, half = _along(table)
        along = 0.5 * (table.footprint[1, 1] - table.footprint[0, 1])  # the chair is at the -y end
        xy = table.centre - facing * (half + 0.36) + np.array([0.0, along - 0.2])
        yaw, end = _yaw(facing), self._hold()

        def lean(w: float) -> np.ndarray:
            return self._rest(body_rotation(yaw, 0.6 * w), xy, poses.leaning(w))

        amount = fit_blend(lean, self.supports, self._support_index(table))
        return [Keyframe(0.0, xy, yaw, 0.0, poses.stand()), Keyframe(0.3 * end, xy, yaw, 0.0, poses.stand()),
                Keyframe(end, xy, yaw, 0.6 * amount, poses.leaning(amount))]

    def _walk(self, times: np.ndarray, offset: float) -> list[PosedBody]:
        sofa = self.scene.get("sofa")
        facing, half = _along(sofa)
        start = sofa.centre + facing * (half + 0.6) + np.array([offset, 0.0])
        duration = (len(times) - 1) / self.cfg.fps if len(times) > 1 else 0.0
        heading = np.array([0.25, 0.0]) + facing  # towards the camera, slightly sideways
        heading /= np.linalg.norm(heading)
        yaw = _yaw(heading)
        R = body_rotation(yaw)
        bodies = []
        for t in times:
            distance = self.cfg.walk_speed * duration * t
            phase = 2 * np.pi * distance / 1.3  # one gait cycle per 1.3 m
            bodies.append(self.body(R, start + heading * distance, poses.walk(phase)))
        return bodies

