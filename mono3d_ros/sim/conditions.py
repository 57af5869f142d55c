"""Time of day and weather of the driving world: lighting, fog, sensor noise, headlights, rain streaks."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mono3d_ros.sim.render import Lighting, PointLight


@dataclass(frozen=True)
class Condition:
    name: str
    lighting: Lighting
    headlights: bool = False
    street_lights: bool = False
    rain: float = 0.0  # fraction of image columns that carry a rain streak
    wet_road: float = 0.0  # albedo darkening of the road (0..1)


def _v(*x: float) -> np.ndarray:
    return np.array(x, dtype=np.float64)


CONDITIONS: dict[str, Condition] = {
    "day": Condition("day", Lighting()),
    "dusk": Condition("dusk", Lighting(
        sun_direction=_v(-0.8, 0.35, 0.12), sun_rgb=_v(0.9, 0.5, 0.25), ambient_rgb=_v(0.15, 0.12, 0.16),
        sky_zenith_rgb=_v(0.12, 0.12, 0.3), sky_horizon_rgb=_v(0.8, 0.42, 0.2), exposure=1.4,
        noise_sigma=0.006, shot_noise=0.0005, window_glow=_v(0.08, 0.06, 0.03), lamp_glow=0.5), headlights=True,
        street_lights=True),
    "night": Condition("night", Lighting(
        sun_rgb=_v(0.0, 0.0, 0.0), ambient_rgb=_v(0.004, 0.005, 0.008), sky_zenith_rgb=_v(0.003, 0.004, 0.01),
        sky_horizon_rgb=_v(0.02, 0.018, 0.02), shadows=False, exposure=1.8, noise_sigma=0.012,
        shot_noise=0.003, window_glow=_v(0.3, 0.22, 0.1), lamp_glow=2.0), headlights=True,
        street_lights=True),
    "rain": Condition("rain", Lighting(
        sun_rgb=_v(0.15, 0.15, 0.16), ambient_rgb=_v(0.4, 0.42, 0.46), sky_zenith_rgb=_v(0.4, 0.42, 0.45),
        sky_horizon_rgb=_v(0.55, 0.56, 0.58), fog_density=0.012, fog_rgb=_v(0.5, 0.52, 0.55), shadows=False,
        noise_sigma=0.006, lamp_glow=0.3), headlights=True, rain=0.08, wet_road=0.35),
    "fog": Condition("fog", Lighting(
        sun_rgb=_v(0.2, 0.2, 0.2), ambient_rgb=_v(0.5, 0.5, 0.52), sky_zenith_rgb=_v(0.7, 0.7, 0.72),
        sky_horizon_rgb=_v(0.75, 0.75, 0.76), fog_density=0.045, fog_rgb=_v(0.72, 0.72, 0.74), shadows=False),
        headlights=True),
}


def headlights(T_world_vehicle: np.ndarray, intensity: float = 14.0) -> tuple[PointLight, ...]:
    """Two forward spot lights at the vehicle's front corners, aimed slightly down."""
    R, t = T_world_vehicle[:3, :3], T_world_vehicle[:3, 3]
    aim = R @ np.array([1.0, 0.0, -0.04])
    aim /= np.linalg.norm(aim)
    return tuple(PointLight(R @ np.array([1.9, y, 0.7]) + t, np.array([1.0, 0.95, 0.85]) * intensity, aim, 0.82)
                 for y in (0.7, -0.7))


def street_lights(lamps: np.ndarray, near: np.ndarray, count: int = 8,
                  intensity: float = 2.5) -> tuple[PointLight, ...]:
    """The ``count`` street lamps nearest to ``near`` as warm point lights."""
    if len(lamps) == 0:
        return ()
    order = np.argsort(((lamps - near) ** 2).sum(axis=1))[:count]
    return tuple(PointLight(lamps[i], np.array([1.0, 0.8, 0.5]) * intensity) for i in order)


def add_rain(rgb: np.ndarray, amount: float, rng: np.random.Generator) -> np.ndarray:
    """Bright, slightly slanted streaks over ``amount`` of the columns (rain drops in the exposure)."""
    if amount <= 0:
        return rgb
    h, w, _ = rgb.shape
    out = rgb.astype(np.float32)
    count = int(amount * w * 3)
    x0 = rng.uniform(0, w, count)
    y0 = rng.uniform(-0.2 * h, h, count)
    length = rng.uniform(0.05, 0.2, count) * h
    for step in np.linspace(0.0, 1.0, 8):
        x = np.clip((x0 + 0.15 * length * step).astype(int), 0, w - 1)
        y = (y0 + length * step).astype(int)
        ok = (y >= 0) & (y < h)
        out[y[ok], x[ok]] = out[y[ok], x[ok]] * 0.6 + 0.4 * 200.0
    return out.astype(np.uint8)
