"""Solid (3-D procedural) textures: albedo as a function of the world position of a surface point.

Generic, shared by the driving and indoor worlds (sim-indoor: use :class:`Texture` kinds and
:func:`albedo`; add new kinds here rather than copying the noise).  Textures are *solid*: the pattern
is evaluated at the 3-D hit point, so it is consistent across views and frames (what photometric
view-synthesis losses need) and has detail down to a few centimetres.
"""
from __future__ import annotations

from enum import IntEnum

import numpy as np


class Texture(IntEnum):
    """Surface pattern kinds; the per-face base colour is modulated by the kind's pattern."""

    PLAIN = 0
    ASPHALT = 1
    MARKING = 2
    PAVING = 3
    GRASS = 4
    FACADE = 5
    BRICK = 6
    PAINT = 7
    GLASS = 8
    FOLIAGE = 9
    BARK = 10
    METAL = 11
    CONCRETE = 12
    FABRIC = 13
    SKIN = 14
    RUBBER = 15
    WOOD = 16
    LAMP = 17  # light sources (vehicle lamps, street-lamp heads): their colour glows at night


_DRY_GRASS = np.array([0.36, 0.32, 0.16], dtype=np.float32)
_PRIMES = np.array([73856093, 19349663, 83492791], dtype=np.int64)


def _mix(n: np.ndarray, seed_term: np.int64) -> np.ndarray:
    """Integer hash of lattice keys to values in [-1, 1]."""
    n = n ^ seed_term
    n = (n ^ (n >> 13)) * np.int64(1274126177)
    n = n ^ (n >> 16)
    return (n & 0xFFFF).astype(np.float32) * np.float32(1 / 32767.5) - np.float32(1.0)


def value_noise(p: np.ndarray, seed: int = 0) -> np.ndarray:
    """Smooth 3-D value noise in [-1, 1] at points (N, 3), unit lattice spacing (trilinear, smoothstep)."""
    base = np.floor(p)
    f = (p - base).astype(np.float32, copy=False)
    w = f * f * (3.0 - 2.0 * f)
    key = base.astype(np.int64) * _PRIMES  # corner keys are sums of per-axis terms
    seed_term = np.int64(seed * 2654435761 % (1 << 31))
    kx = (key[:, 0], key[:, 0] + _PRIMES[0])
    ky = (key[:, 1], key[:, 1] + _PRIMES[1])
    kz = (key[:, 2], key[:, 2] + _PRIMES[2])
    wx, wy, wz = w[:, 0], w[:, 1], w[:, 2]
    planes = []
    for z in kz:
        rows = []
        for y in ky:
            a, b = _mix(kx[0] + y + z, seed_term), _mix(kx[1] + y + z, seed_term)
            rows.append(a + wx * (b - a))
        planes.append(rows[0] + wy * (rows[1] - rows[0]))
    return planes[0] + wz * (planes[1] - planes[0])


def fbm(p: np.ndarray, octaves: int = 3, seed: int = 0) -> np.ndarray:
    """Fractal sum of ``octaves`` value-noise octaves (frequency x2, amplitude x0.5), roughly in [-1, 1]."""
    total = np.zeros(len(p), dtype=np.float32)
    amplitude, norm = 1.0, 0.0
    for octave in range(octaves):
        total += amplitude * value_noise(p * (2.0 ** octave), seed + octave)
        norm += amplitude
        amplitude *= 0.5
    return total / norm


def _wall_coordinate(p: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Horizontal coordinate along a vertical wall (tangent = up x normal)."""
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-6)
    return (p[:, :2] * t).sum(axis=1)


WINDOW_PERIOD = (2.6, 3.1)  # metres along the wall, metres in height


def _window_mask(p: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Window panes of a facade: a grid on vertical walls from 1 m up."""
    s, z = _wall_coordinate(p, n), p[:, 2]
    return ((np.abs(n[:, 2]) < 0.5) & (_stripes(s + 0.4, WINDOW_PERIOD[0], 0.5) > 0)
            & (_stripes(z - 0.9, WINDOW_PERIOD[1], 0.55) > 0) & (z > 1.0))


def lit_windows(kinds: np.ndarray, points: np.ndarray, normals: np.ndarray, share: float = 0.35) -> np.ndarray:
    """Mask of points on window panes of facades that are lit at night (``share`` of the windows, fixed per
    window by a hash of its grid cell, so the same windows stay lit across frames and views)."""
    facade = np.isin(kinds, (Texture.FACADE, Texture.BRICK))
    out = np.zeros(len(points), dtype=bool)
    if facade.any():
        p, n = points[facade].astype(np.float32), normals[facade].astype(np.float32)
        cell = np.stack([np.floor((_wall_coordinate(p, n) + 0.4) / WINDOW_PERIOD[0]),
                         np.floor((p[:, 2] - 0.9) / WINDOW_PERIOD[1]), np.round(np.arctan2(n[:, 1], n[:, 0]))],
                        1).astype(np.int64)
        on = _mix((cell * _PRIMES).sum(axis=1), np.int64(7)) < 2 * share - 1
        out[facade] = _window_mask(p, n) & on
    return out


def _stripes(x: np.ndarray, period: float, duty: float) -> np.ndarray:
    """1 where ``x`` lies in the first ``duty`` fraction of each period, else 0."""
    return (np.mod(x / period, 1.0) < duty).astype(np.float32)


def _pattern(kind: Texture, p: np.ndarray, n: np.ndarray, colour: np.ndarray) -> np.ndarray:
    """Albedo (N, 3) of one texture kind."""
    k = lambda scale, octaves=1, seed=0: fbm(p * scale, octaves, seed)[:, None]  # noqa: E731
    if kind == Texture.ASPHALT:
        return colour * (1.0 + 0.18 * k(0.4, 2, 1) + 0.16 * k(9.0, 2, 2) + 0.14 * k(45.0, 1, 3))
    if kind == Texture.MARKING:
        return colour * (0.88 + 0.1 * k(12.0, 2, 4)) - 0.15 * np.clip(k(1.5, 2, 5), 0, 1)
    if kind == Texture.PAVING:
        grout = np.maximum(_stripes(p[:, 0], 0.6, 0.06), _stripes(p[:, 1], 0.3, 0.1))[:, None]
        return colour * (1.0 + 0.12 * k(25.0, 1, 6) + 0.08 * k(1.6, 1, 7)) * (1.0 - 0.35 * grout)
    if kind == Texture.GRASS:
        dry = np.clip(0.5 + 0.6 * k(0.35, 2, 8), 0, 1)
        tint = colour * (1 - dry) + _DRY_GRASS * dry
        return tint * (1.0 + 0.25 * k(6.0, 2, 9) + 0.22 * k(40.0, 1, 10))
    if kind in (Texture.FACADE, Texture.BRICK):
        s = _wall_coordinate(p, n)
        z = p[:, 2]
        if kind == Texture.BRICK:
            row = np.floor(z / 0.075)
            mortar = np.maximum(_stripes(z, 0.075, 0.15), _stripes(s + 0.125 * (row % 2), 0.25, 0.08))
            wall = colour * (1.0 + 0.15 * k(8.0, 1, 11)) * (1 - 0.3 * mortar[:, None])
        else:
            wall = colour * (1.0 + 0.08 * k(2.0, 2, 12) + 0.06 * k(30.0, 1, 13))
        window = _window_mask(p, n)
        glass = np.array([0.12, 0.15, 0.2], dtype=np.float32) * (1.0 + 0.6 * np.clip(k(0.7, 1, 14), 0, 1))
        return np.where(window[:, None], glass, wall)
    if kind == Texture.PAINT:
        return colour * (1.0 + 0.05 * k(3.0, 1, 15) + 0.04 * k(35.0, 1, 16))
    if kind == Texture.GLASS:
        sky = np.clip(0.5 + 0.5 * n[:, 2:3], 0, 1)
        return colour * (0.6 + 0.8 * sky) * (1.0 + 0.2 * k(1.5, 1, 17))
    if kind == Texture.FOLIAGE:
        return colour * (1.0 + 0.35 * k(2.5, 2, 18) + 0.35 * k(14.0, 2, 19))
    if kind == Texture.BARK:
        stretched = p * np.array([18.0, 18.0, 2.5])
        return colour * (1.0 + 0.3 * fbm(stretched, 2, 20)[:, None])
    if kind == Texture.METAL:
        return colour * (1.0 + 0.06 * k(4.0, 2, 21))
    if kind == Texture.CONCRETE:
        return colour * (1.0 + 0.12 * k(1.2, 2, 22) + 0.1 * k(20.0, 1, 23))
    if kind == Texture.FABRIC:
        return colour * (1.0 + 0.1 * k(25.0, 1, 24) + 0.08 * k(3.0, 1, 25))
    if kind == Texture.RUBBER:
        return colour * (1.0 + 0.2 * k(20.0, 1, 26))
    if kind == Texture.WOOD:
        s = _wall_coordinate(p, n)
        plank = _stripes(s, 0.15, 0.12)[:, None]
        return colour * (1.0 + 0.2 * fbm(p * np.array([3.0, 3.0, 25.0]), 2, 27)[:, None]) * (1 - 0.4 * plank)
    return colour * (1.0 + 0.05 * k(10.0, 1, 28))  # PLAIN, SKIN


def albedo(kinds: np.ndarray, colours: np.ndarray, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Linear albedo (N, 3) in [0, 1] of surface points with per-point texture kind and base colour."""
    out = np.empty((len(points), 3), dtype=np.float32)
    points = points.astype(np.float32)  # ~0.1 mm at 1 km: plenty for textures, and faster
    normals = normals.astype(np.float32)
    order = np.argsort(kinds, kind="stable")
    bounds = np.searchsorted(kinds[order], np.arange(len(Texture) + 1))
    for kind in range(len(Texture)):
        sel = order[bounds[kind]:bounds[kind + 1]]
        if len(sel):
            out[sel] = _pattern(Texture(kind), points[sel], normals[sel], colours[sel].astype(np.float32))
    return np.clip(out, 0.0, 1.0)
