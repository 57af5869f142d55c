"""One indoor sequence: room, static camera, people in motion, deformation, rendering and ground truth per frame.

Ground truth is in the camera optical frame (what MoCap consumes); the room frame (z up) is kept alongside
(``T_room_cam``) for the PROX-like export, whose scene PLY lives in the world frame with a cam2world matrix.
Deterministic from ``cfg.seed``: every random choice draws from generators seeded by it.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Iterable, Iterator

import numpy as np

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.labels import INDOOR_ID
from mono3d_ros.sim.indoor_camera import intrinsics, invert, look_at
from mono3d_ros.sim.indoor_config import SequenceConfig
from mono3d_ros.sim.indoor_deform import SoftFurniture, contacts
from mono3d_ros.sim.indoor_keypoints import Detections, detect
from mono3d_ros.sim.indoor_motion import MotionBuilder
from mono3d_ros.sim.indoor_people import PosedBody, Poser, sample_betas
from mono3d_ros.sim.indoor_render import IndoorRenderer, dress, person_mesh
from mono3d_ros.sim.indoor_room import build_room, room_size
from mono3d_ros.sim.indoor_scene import IndoorScene

WALK_LANES = (1.0, -1.0, 2.0, -2.0)  # x offsets (metres) of the extra people's walking paths
PERSON_MASK_VALUE = 255


@dataclass
class PersonTruth:
    """One person in one frame, camera frame: mesh vertices, skeleton joints, 23 landmarks (COCO-17 + feet),
    contact vertex mask, and the body-model parameters (``global_orient``/``transl`` in the camera frame)."""

    vertices: np.ndarray
    joints: np.ndarray
    landmarks: np.ndarray
    contact: np.ndarray
    global_orient: np.ndarray
    body_pose: np.ndarray
    betas: np.ndarray
    transl: np.ndarray


@dataclass
class IndoorFrame:
    """Rendered images and ground truth of one frame (camera frame)."""

    index: int
    stamp_ns: int
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 z in metres, NaN where nothing is hit
    semantic: np.ndarray  # (H, W) uint8 INDOOR ids
    mask: np.ndarray  # (H, W) uint8, 255 on visible person pixels
    detections: Detections  # 23 landmarks per person (COCO-17 first)
    people: list[PersonTruth]
    scene_vertices: np.ndarray  # (V, 3) deformed scene
    scene_moved: np.ndarray  # indices of the scene vertices that moved

    @property
    def coco17(self) -> np.ndarray:
        """(P, 17, 3) detector-like COCO-17 keypoints (u, v, score)."""
        return self.detections.keypoints[:, :17]


@dataclass
class IndoorSequence:
    """A generated sequence: the static parts, and :meth:`frames` rendering frame after frame."""

    cfg: SequenceConfig
    scene: IndoorScene  # room frame, undeformed
    camera: PinholeCamera
    T_room_cam: np.ndarray
    body_faces: np.ndarray
    body_parts: np.ndarray
    bodies: list[list[PosedBody]]  # [person][frame], room frame
    outfits: list = field(default_factory=list)

    @property
    def T_cam_room(self) -> np.ndarray:
        return invert(self.T_room_cam)

    @property
    def num_frames(self) -> int:
        return len(self.bodies[0])

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        T = self.T_cam_room
        return points @ T[:3, :3].T + T[:3, 3]

    def scene_in_camera(self) -> np.ndarray:
        """Undeformed scene vertices in the camera frame."""
        return self.to_camera(self.scene.vertices)

    def frames(self, indices: Iterable[int] | None = None) -> Iterator[IndoorFrame]:
        """Render the frames ``indices`` (all by default) in order; each frame depends only on its own index."""
        cfg = self.cfg
        soft = SoftFurniture(self.scene, cfg.deform)
        renderer = IndoorRenderer(self.scene, self.camera, self.T_room_cam)
        lateral = max(cfg.room.structure_spacing, cfg.room.rigid_spacing, cfg.room.deformable_spacing)
        period_ns = int(round(1e9 / cfg.motion.fps))
        for i in range(self.num_frames) if indices is None else indices:
            rng = np.random.default_rng([cfg.seed, 7, i])
            bodies = [person[i] for person in self.bodies]
            deformation = soft.deform(np.concatenate([b.vertices for b in bodies]))
            rays = renderer.ray_scene(deformation.vertices, [person_mesh(b.vertices, self.body_faces, o)
                                                              for b, o in zip(bodies, self.outfits)])
            view = renderer.render(rays, rng)
            normals = self.scene.vertex_normals(deformation.vertices)
            landmarks_cam = np.stack([self.to_camera(b.landmarks) for b in bodies])
            detections = detect(landmarks_cam, self.camera, self.T_room_cam, rays, cfg.keypoints, rng)
            people = [self._truth(b, contacts(b.vertices, deformation.vertices, normals,
                                              cfg.deform.contact_distance, lateral)) for b in bodies]
            mask = np.where(view.semantic == INDOOR_ID["person"], PERSON_MASK_VALUE, 0).astype(np.uint8)
            yield IndoorFrame(i, (i + 1) * period_ns, view.rgb, view.depth, view.semantic, mask, detections,
                              people, self.to_camera(deformation.vertices), deformation.moved)

    def _truth(self, body: PosedBody, contact: np.ndarray) -> PersonTruth:
        from scipy.spatial.transform import Rotation

        R = self.T_cam_room[:3, :3] @ Rotation.from_rotvec(body.global_orient).as_matrix()
        return PersonTruth(self.to_camera(body.vertices).astype(np.float32),
                           self.to_camera(body.joints).astype(np.float32),
                           self.to_camera(body.landmarks).astype(np.float32), contact,
                           Rotation.from_matrix(R).as_rotvec(), body.body_pose, body.betas,
                           self.to_camera(body.transl[None])[0])


def generate(cfg: SequenceConfig, poser: Poser | None = None) -> IndoorSequence:
    """Build room, people and motions, and place the camera so it sees them; frames render lazily."""
    if cfg.people < 1:
        raise ValueError(f"need at least one person, got {cfg.people}")
    if cfg.motion.frames < 1:
        raise ValueError(f"need at least one frame, got {cfg.motion.frames}")
    poser = Poser() if poser is None else poser
    rng = np.random.default_rng([cfg.seed, 1])
    scene = build_room(cfg.room)
    size = room_size(scene)
    bodies, outfits = [], []
    for k in range(cfg.people):
        betas = sample_betas(cfg.person, rng, poser.model.num_betas)
        motion = cfg.motion if k == 0 else replace(cfg.motion, motion="walk")
        builder = MotionBuilder(scene, size, poser, betas, motion, rng)
        bodies.append(builder.frames(walk_offset=0.0 if k == 0 else WALK_LANES[(k - 1) % len(WALK_LANES)]))
        outfits.append(dress(poser.part_ids, rng))
    target = np.mean([b.transl for b in bodies[0]], axis=0)
    T_room_cam = _camera_pose(cfg, target, size, rng)
    return IndoorSequence(cfg, scene, intrinsics(cfg.camera), T_room_cam, poser.faces, poser.part_ids, bodies,
                          outfits)


def _camera_pose(cfg: SequenceConfig, target: np.ndarray, size: tuple[float, float],
                 rng: np.random.Generator) -> np.ndarray:
    cam = cfg.camera
    height = float(rng.uniform(1.5, 1.9)) if cam.mount_height is None else cam.mount_height
    lateral = float(rng.uniform(-0.8, 0.8)) if cam.lateral is None else cam.lateral
    x = float(np.clip(target[0] + lateral, 0.3, size[0] - 0.3))
    return look_at(np.array([x, cam.wall_distance, height]), target)

