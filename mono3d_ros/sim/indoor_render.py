"""Rendering of the indoor world through the shared ray caster (:mod:`mono3d_ros.sim.render`).

The rigid part of the room (floor, walls, table, chair, shelf) is the static embree scene, built once; the
deformed soft furniture and the people form the dynamic mesh of each frame.  People are coloured by body
region (skin, shirt, trousers, shoes; per person from the seed) and shaded like everything else.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mono3d_ros.body import PART_ID
from mono3d_ros.camera import PinholeCamera
from mono3d_ros.labels import INDOOR_ID
from mono3d_ros.sim.indoor_scene import IndoorScene
from mono3d_ros.sim.mesh import SceneMesh
from mono3d_ros.sim.render import Lighting, PointLight, RayScene, View, camera_rays, render_view
from mono3d_ros.sim.textures import Texture

_SKINS = ((0.62, 0.42, 0.32), (0.45, 0.3, 0.2), (0.27, 0.16, 0.1), (0.7, 0.52, 0.42))
_SHIRTS = ((0.6, 0.1, 0.1), (0.1, 0.3, 0.6), (0.8, 0.8, 0.75), (0.15, 0.45, 0.2), (0.7, 0.55, 0.1))
_TROUSERS = ((0.08, 0.1, 0.2), (0.25, 0.25, 0.27), (0.35, 0.28, 0.18), (0.05, 0.05, 0.05))
_SHOE = (0.1, 0.08, 0.07)

_SKIN_PARTS = ("head", "left_hand", "right_hand")
_SLEEVE_PARTS = ("left_forearm", "right_forearm")
_SHIRT_PARTS = ("torso", "back", "left_upper_arm", "right_upper_arm")
_SHOE_PARTS = ("left_foot", "right_foot")

INDOOR_LIGHTING = Lighting(
    sun_direction=np.array([0.25, -0.35, 0.9]),  # a ceiling window / diffuse key light from above the camera side
    sun_rgb=np.array([0.75, 0.72, 0.65]),
    ambient_rgb=np.array([0.42, 0.42, 0.45]),
    sky_zenith_rgb=np.array([0.5, 0.5, 0.5]),
    sky_horizon_rgb=np.array([0.5, 0.5, 0.5]),
    shadows=True,
    noise_sigma=0.006,
)


@dataclass(frozen=True)
class Outfit:
    """Per-vertex base colours and texture kinds of one person's mesh."""

    colours: np.ndarray  # (V, 3)
    textures: np.ndarray  # (V,)


def dress(part_ids: np.ndarray, rng: np.random.Generator) -> Outfit:
    """Skin, shirt (long or short sleeves), trousers and shoes by body part."""
    skin, shirt, trousers = (np.asarray(p[rng.integers(len(p))]) for p in (_SKINS, _SHIRTS, _TROUSERS))
    long_sleeves = bool(rng.integers(2))
    colours = np.tile(trousers, (len(part_ids), 1))
    textures = np.full(len(part_ids), int(Texture.FABRIC), np.uint8)

    def paint(parts: tuple[str, ...], colour: np.ndarray, texture: Texture) -> None:
        sel = np.isin(part_ids, [PART_ID[p] for p in parts])
        colours[sel] = colour
        textures[sel] = int(texture)

    paint(_SHIRT_PARTS, shirt, Texture.FABRIC)
    paint(_SLEEVE_PARTS, shirt if long_sleeves else skin, Texture.FABRIC if long_sleeves else Texture.SKIN)
    paint(_SKIN_PARTS, skin, Texture.SKIN)
    paint(_SHOE_PARTS, np.asarray(_SHOE), Texture.RUBBER)
    return Outfit(colours.astype(np.float32), textures)


def person_mesh(vertices: np.ndarray, faces: np.ndarray, outfit: Outfit) -> SceneMesh:
    """A posed person as a renderable mesh (face attributes from its first corner)."""
    corner = faces[:, 0]
    return SceneMesh(vertices, faces, np.full(len(faces), INDOOR_ID["person"], np.uint8), outfit.textures[corner],
                     outfit.colours[corner])


class IndoorRenderer:
    """Renders frames of one room from one static camera."""

    def __init__(self, scene: IndoorScene, camera: PinholeCamera, T_room_cam: np.ndarray) -> None:
        self.scene, self.camera, self.T_room_cam = scene, camera, T_room_cam
        rigid_faces = ~scene.deformable_mask[scene.faces].any(axis=1)
        self.soft_faces = ~rigid_faces
        self.static = RayScene(scene.render_mesh(face_mask=rigid_faces))
        self.rays = camera_rays(camera)
        lo, hi = scene.vertices.min(axis=0), scene.vertices.max(axis=0)
        self.lights = (PointLight(np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2] - 0.1]),
                                  np.array([1.2, 1.1, 0.95])),)

    def ray_scene(self, scene_vertices: np.ndarray, people: list[SceneMesh]) -> RayScene:
        """Static room + deformed soft furniture + people (room frame)."""
        soft = self.scene.render_mesh(scene_vertices, self.soft_faces)
        return self.static.with_dynamic(SceneMesh.concatenate([soft] + people))

    def render(self, rays: RayScene, rng: np.random.Generator) -> View:
        return render_view(rays, self.camera, self.T_room_cam, INDOOR_LIGHTING, rng, self.lights, self.rays)
