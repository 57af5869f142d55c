"""Road centreline parametrised by arc length, and the road-aligned frame (s along, l left, z up).

World frame of the driving world: x east, y north, z up, ground at z = 0.  The curvature is a smooth
random sum of sinusoids (radius never below ``min_radius``), integrated into heading and position.
"""
from __future__ import annotations

import numpy as np


class Road:
    """Centreline sampled every ``step`` metres of arc length over ``[0, length]``."""

    def __init__(self, length: float, rng: np.random.Generator, min_radius: float = 250.0,
                 step: float = 1.0) -> None:
        self.step = step
        self.s = np.arange(0.0, length + step, step)
        phases = rng.uniform(0, 2 * np.pi, 2)
        wavelengths = rng.uniform(150.0, 400.0, 2)
        amplitude = 0.5 / min_radius
        weights = rng.uniform(-1.0, 1.0, 2)
        curvature = amplitude * sum(w * np.sin(2 * np.pi * self.s / lam + ph)
                                    for w, lam, ph in zip(weights, wavelengths, phases))
        self.heading = np.concatenate([[0.0], np.cumsum(curvature[:-1] * step)])
        xy = np.stack([np.cos(self.heading), np.sin(self.heading)], axis=1) * step
        self.xy = np.concatenate([[[0.0, 0.0]], np.cumsum(xy[:-1], axis=0)])

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def heading_at(self, s: np.ndarray | float) -> np.ndarray:
        return np.interp(s, self.s, self.heading)

    def to_world(self, s: np.ndarray | float, l: np.ndarray | float, z: np.ndarray | float = 0.0) -> np.ndarray:
        """World points (..., 3) at arc length ``s``, lateral offset ``l`` (left positive), height ``z``."""
        s, l, z = np.broadcast_arrays(np.asarray(s, float), np.asarray(l, float), np.asarray(z, float))
        x = np.interp(s, self.s, self.xy[:, 0])
        y = np.interp(s, self.s, self.xy[:, 1])
        th = self.heading_at(s)
        return np.stack([x - np.sin(th) * l, y + np.cos(th) * l, z], axis=-1)

    def frame(self, s: float, l: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> np.ndarray:
        """4x4 pose of the road-aligned frame at (s, l, z), rotated by extra ``yaw`` about z."""
        th = float(self.heading_at(s)) + yaw
        T = np.eye(4)
        T[:3, :3] = [[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]]
        T[:3, 3] = self.to_world(s, l, z)
        return T
