"""Physically plausible root heights: rest the body on the floor and on the furniture under it.

For every support (the floor, each piece of furniture) the body vertices above its footprint give the pelvis
height at which the lowest of them touches the support's top, pressed in by ``sink`` for deformable ones (the
deformation model then yields the surface the body rests on).  The body rests on the highest requirement, so
feet stay on the floor while standing and the pelvis lands on the seat when sitting.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from mono3d_ros.sim.indoor_scene import Furniture


@dataclass(frozen=True)
class Support:
    """A horizontal support: footprint (2, 2) [[xmin, ymin], [xmax, ymax]], top height and allowed sink."""

    footprint: np.ndarray
    top: float
    sink: float = 0.0


def supports_of(furniture: list[Furniture], room: tuple[float, float], sink: float,
                margin: float = 0.01) -> list[Support]:
    """The floor plus every piece of furniture (deformable ones with ``sink``; shelves excluded: nobody sits there).

    Furniture footprints shrink by ``margin`` so that calves hanging at a seat's front edge do not count as
    sitting on it (they may touch its front face instead)."""
    floor = Support(np.array([[0.0, 0.0], [room[0], room[1]]]), 0.0)
    pieces = [Support(f.footprint + np.array([[margin, margin], [-margin, -margin]]), f.top,
                      sink if f.deformable else 0.0) for f in furniture if f.name != "shelf"]
    return [floor] + pieces


def required_heights(vertices: np.ndarray, supports: list[Support]) -> np.ndarray:
    """Per support, the z offset that makes the body (``vertices`` posed with pelvis z = 0) rest on it
    (``-inf`` where no vertex lies over the footprint)."""
    out = np.full(len(supports), -np.inf)
    for i, s in enumerate(supports):
        over = np.all((vertices[:, :2] >= s.footprint[0]) & (vertices[:, :2] <= s.footprint[1]), axis=1)
        if over.any():
            out[i] = s.top - s.sink - vertices[over, 2].min()
    return out


def settle_height(vertices: np.ndarray, supports: list[Support]) -> float:
    """Pelvis z offset resting the body on its highest requirement."""
    return float(required_heights(vertices, supports).max())


def fit_blend(evaluate: Callable[[float], np.ndarray], supports: list[Support], target: int,
              steps: int = 12) -> float:
    """Blend weight in [0, 1] for which the body rests on support ``target`` and on the floor at once.

    ``evaluate(w)`` gives the body vertices (pelvis z = 0) of the pose blended by ``w``; the floor requirement
    must fall below the target's as ``w`` grows (e.g. a knee extending moves the feet up).  Bisection on the
    gap floor - target; returns 1 if even ``w = 1`` leaves the feet below the floor.
    """
    def gap(w: float) -> float:
        heights = required_heights(evaluate(w), supports)
        return float(heights[0] - heights[target])

    if gap(0.0) <= 0.0:
        return 0.0
    if gap(1.0) > 0.0:
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(mid) > 0.0 else (lo, mid)
    return hi
