"""Ray-cast rendering with exact ground truth: RGB, z-depth and semantic label per pixel.

Generic, shared by the driving and indoor worlds (sim-indoor: build a :class:`RayScene` from your
:class:`~mono3d_ros.sim.mesh.SceneMesh` and call :func:`render_view`).  Rays go through pixel centres
(:class:`~mono3d_ros.camera.PinholeCamera` convention); embree (trimesh's ``ray_pyembree``) finds the
first triangle for all pixels at once, the hit distance is the exact ray/plane distance of that triangle.
Shading is Lambertian: albedo x (ambient + sun x cos x shadow + point/spot lights) plus emission (lit
windows, LAMP faces) at night, a sky gradient where no triangle is hit, exponential fog, sensor noise
(read + shot), then sRGB gamma.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from trimesh.ray.ray_pyembree import RayMeshIntersector

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.sim.mesh import SceneMesh
from mono3d_ros.sim.textures import Texture, albedo, lit_windows


@dataclass
class Hits:
    """First hits of N rays: ``hit`` mask, distance ``t`` (inf where no hit) and, for hit rays only,
    the world ``points``, ``normals`` (facing the ray origin), ``labels``, ``textures``, ``colours``."""

    hit: np.ndarray
    t: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    labels: np.ndarray
    textures: np.ndarray
    colours: np.ndarray


class _Layer:
    """One embree scene over a SceneMesh with its face normals and a vertex per face for ray/plane distances."""

    def __init__(self, mesh: SceneMesh) -> None:
        self.mesh = mesh
        tm = mesh.trimesh()
        self.normals = np.asarray(tm.face_normals, dtype=np.float64)
        self.anchor = mesh.vertices[mesh.faces[:, 0]]
        self.intersector = RayMeshIntersector(tm) if mesh.num_faces else None

    def first(self, origins: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(face index or -1, distance or inf) per ray."""
        t = np.full(len(origins), np.inf)
        if self.intersector is None:
            return np.full(len(origins), -1), t
        face = self.intersector.intersects_first(origins, dirs)
        ok = face >= 0
        n = self.normals[face[ok]]
        denom = (n * dirs[ok]).sum(axis=1)
        denom = np.where(np.abs(denom) < 1e-12, 1e-12, denom)
        t[ok] = (n * (self.anchor[face[ok]] - origins[ok])).sum(axis=1) / denom
        return face, t

    def any(self, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        if self.intersector is None:
            return np.zeros(len(origins), dtype=bool)
        return self.intersector.intersects_any(origins, dirs)


class RayScene:
    """A static mesh (embree scene built once) plus an optional dynamic mesh (rebuilt per frame)."""

    def __init__(self, static: SceneMesh, dynamic: SceneMesh | None = None) -> None:
        self._static = _Layer(static)
        self._dynamic = _Layer(dynamic) if dynamic is not None and dynamic.num_faces else None

    def with_dynamic(self, dynamic: SceneMesh) -> "RayScene":
        """Same static scene (shared embree scene) with a new dynamic mesh."""
        scene = RayScene.__new__(RayScene)
        scene._static = self._static
        scene._dynamic = _Layer(dynamic) if dynamic.num_faces else None
        return scene

    def cast(self, origins: np.ndarray, dirs: np.ndarray) -> Hits:
        """First hits of rays with unit directions ``dirs`` (N, 3) from ``origins`` (N, 3) or (3,)."""
        origins = np.broadcast_to(np.asarray(origins, dtype=np.float64), dirs.shape).copy()
        layers = [self._static] + ([self._dynamic] if self._dynamic is not None else [])
        results = [layer.first(origins, dirs) for layer in layers]
        t = np.minimum.reduce([r[1] for r in results])
        hit = np.isfinite(t) & (t > 0)
        t = np.where(hit, t, np.inf)
        idx = np.flatnonzero(hit)
        points = origins[idx] + dirs[idx] * t[idx, None]
        normals = np.empty((len(idx), 3))
        labels = np.empty(len(idx), np.uint8)
        textures = np.empty(len(idx), np.uint8)
        colours = np.empty((len(idx), 3), np.float32)
        for layer, (face, t_layer) in zip(layers, results):
            mine = t_layer[idx] == t[idx]
            f = face[idx[mine]]
            normals[mine] = layer.normals[f]
            labels[mine] = layer.mesh.labels[f]
            textures[mine] = layer.mesh.textures[f]
            colours[mine] = layer.mesh.colours[f]
        flip = (normals * dirs[idx]).sum(axis=1) > 0
        normals[flip] *= -1
        return Hits(hit, t, points, normals, labels, textures, colours)

    def occluded(self, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Whether each ray (towards a light at infinity) hits anything."""
        blocked = self._static.any(origins, dirs)
        if self._dynamic is not None:
            blocked |= self._dynamic.any(origins, dirs)
        return blocked


@dataclass(frozen=True)
class PointLight:
    """A point or spot light (world position, linear RGB intensity at 1 m); ``direction``/``cos_cone`` make it a spot."""

    position: np.ndarray
    intensity: np.ndarray
    direction: np.ndarray | None = None
    cos_cone: float = -1.0


@dataclass(frozen=True)
class Lighting:
    """Sun + ambient + sky + fog + sensor model (all colours linear RGB)."""

    sun_direction: np.ndarray = field(default_factory=lambda: np.array([0.45, 0.55, 0.7]))  # towards the sun
    sun_rgb: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.95, 0.85]))
    ambient_rgb: np.ndarray = field(default_factory=lambda: np.array([0.35, 0.38, 0.45]))
    sky_zenith_rgb: np.ndarray = field(default_factory=lambda: np.array([0.18, 0.35, 0.75]))
    sky_horizon_rgb: np.ndarray = field(default_factory=lambda: np.array([0.65, 0.75, 0.9]))
    fog_density: float = 0.0  # 1/m, transmittance exp(-density * distance)
    fog_rgb: np.ndarray = field(default_factory=lambda: np.array([0.7, 0.72, 0.75]))
    shadows: bool = True
    exposure: float = 1.0
    noise_sigma: float = 0.004  # gaussian read noise (linear units)
    shot_noise: float = 0.0  # photon noise scale: sigma = sqrt(shot_noise * value)
    window_glow: np.ndarray | None = None  # linear RGB emitted by lit windows (night), None: off
    lamp_glow: float = 0.0  # emission of LAMP-textured faces, in units of their base colour


@dataclass
class View:
    """One rendered camera image with ground truth: ``rgb`` uint8 (H, W, 3), ``depth`` float32 z in metres
    (NaN where no surface, e.g. sky), ``semantic`` uint8 labels (0 where no surface)."""

    rgb: np.ndarray
    depth: np.ndarray
    semantic: np.ndarray


def camera_rays(camera: PinholeCamera) -> np.ndarray:
    """Directions (H*W, 3) in the optical frame through every pixel centre, with z = 1 (row-major)."""
    u, v = np.meshgrid(np.arange(camera.width, dtype=np.float64), np.arange(camera.height, dtype=np.float64))
    return np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones_like(u)], -1).reshape(-1, 3)


def shade(scene: RayScene, hits: Hits, lighting: Lighting, lights: tuple[PointLight, ...] = ()) -> np.ndarray:
    """Linear RGB (M, 3) of the hit points (Lambertian)."""
    n = hits.normals
    p = hits.points
    base = albedo(hits.textures, hits.colours, p, n)
    sun = np.asarray(lighting.sun_direction, dtype=np.float64)
    sun = sun / np.linalg.norm(sun)
    cos = np.clip(n @ sun, 0.0, None)
    if lighting.shadows and np.any(cos > 0):
        lit = np.flatnonzero(cos > 0)
        blocked = scene.occluded(p[lit] + n[lit] * 0.02, np.broadcast_to(sun, (len(lit), 3)).copy())
        cos[lit[blocked]] = 0.0
    sky_view = 0.75 + 0.25 * n[:, 2:3]  # surfaces facing up see more sky
    light = lighting.ambient_rgb * sky_view + cos[:, None] * lighting.sun_rgb
    for lamp in lights:
        to_light = lamp.position - p
        dist2 = np.maximum((to_light ** 2).sum(axis=1), 0.25)
        to_light /= np.sqrt(dist2)[:, None]
        gain = np.clip((n * to_light).sum(axis=1), 0.0, None) / dist2
        if lamp.direction is not None:
            cos_axis = -(to_light @ lamp.direction)
            gain *= np.clip((cos_axis - lamp.cos_cone) / (1.0 - lamp.cos_cone), 0.0, 1.0) ** 2
        light = light + gain[:, None] * lamp.intensity
    colour = base * light
    if lighting.window_glow is not None:
        colour[lit_windows(hits.textures, p, n)] += lighting.window_glow
    if lighting.lamp_glow > 0:
        lamps = hits.textures == Texture.LAMP
        colour[lamps] += lighting.lamp_glow * hits.colours[lamps]
    return colour


def sky(dirs_world: np.ndarray, lighting: Lighting) -> np.ndarray:
    """Sky colour (N, 3) of unit world directions: horizon-to-zenith gradient."""
    up = np.clip(dirs_world[:, 2:3], 0.0, 1.0) ** 0.6
    return lighting.sky_horizon_rgb * (1 - up) + lighting.sky_zenith_rgb * up


def to_srgb8(linear: np.ndarray, lighting: Lighting, rng: np.random.Generator) -> np.ndarray:
    """Exposure, sensor noise (read + shot), clipping and gamma 2.2 to uint8."""
    x = linear * lighting.exposure
    sigma = np.sqrt(lighting.noise_sigma ** 2 + lighting.shot_noise * np.clip(x, 0, None))
    x = x + sigma * rng.standard_normal(x.shape).astype(np.float32)
    return (np.clip(x, 0.0, 1.0) ** (1 / 2.2) * 255.0 + 0.5).astype(np.uint8)


def render_view(scene: RayScene, camera: PinholeCamera, T_world_cam: np.ndarray, lighting: Lighting,
                rng: np.random.Generator, lights: tuple[PointLight, ...] = (),
                rays_cam: np.ndarray | None = None) -> View:
    """Render ``camera`` at pose ``T_world_cam`` (optical frame -> world).  ``rays_cam`` caches :func:`camera_rays`."""
    rays_cam = camera_rays(camera) if rays_cam is None else rays_cam
    norm = np.linalg.norm(rays_cam, axis=1)
    dirs = (rays_cam / norm[:, None]) @ T_world_cam[:3, :3].T
    hits = scene.cast(T_world_cam[:3, 3], dirs)
    h, w = camera.height, camera.width
    depth = np.full(h * w, np.nan, dtype=np.float32)
    depth[hits.hit] = hits.t[hits.hit] / norm[hits.hit]
    semantic = np.zeros(h * w, dtype=np.uint8)
    semantic[hits.hit] = hits.labels
    colour = sky(dirs, lighting).astype(np.float32)
    colour[hits.hit] = shade(scene, hits, lighting, lights)
    if lighting.fog_density > 0:
        dist = np.where(hits.hit, hits.t, 1e4)
        transmit = np.exp(-lighting.fog_density * dist)[:, None]
        colour = colour * transmit + lighting.fog_rgb * (1 - transmit)
    rgb = to_srgb8(colour.reshape(h, w, 3), lighting, rng)
    return View(rgb, depth.reshape(h, w), semantic.reshape(h, w))
