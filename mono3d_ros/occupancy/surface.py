"""Which occupied voxels can be seen from outside: the ones a visualisation needs (numpy only, no torch).

A solid block of voxels drawn as cubes shows only its outer faces; the hidden interior can be most of the
grid (hundreds of thousands of cubes for a 256x256x32 grid), which makes a CUBE_LIST marker slow to build,
send and draw.  Drawing the surface voxels gives the same picture.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np


def surface_mask(grid: np.ndarray) -> np.ndarray:
    """Occupied voxels of a 3-D ``grid`` (``!= 0``) with at least one empty face neighbour; outside the grid
    counts as empty."""
    occupied = np.asarray(grid) != 0
    if occupied.ndim != 3:
        raise ValueError(f"grid must be 3-D, got shape {occupied.shape}")
    p = np.pad(occupied, 1, constant_values=False)
    interior = (p[:-2, 1:-1, 1:-1] & p[2:, 1:-1, 1:-1] & p[1:-1, :-2, 1:-1] & p[1:-1, 2:, 1:-1]
                & p[1:-1, 1:-1, :-2] & p[1:-1, 1:-1, 2:])
    return occupied & ~interior


def surface_points(grid: np.ndarray, origin: Sequence[float], voxel_size: float, centres: np.ndarray) -> np.ndarray:
    """Boolean mask over ``centres`` (N, 3; voxel centres of ``grid`` whose voxel 0 is centred at ``origin``)
    that keeps the surface voxels."""
    index = np.rint((np.asarray(centres, np.float64) - np.asarray(origin, np.float64)) / voxel_size).astype(np.int64)
    inside = np.all((index >= 0) & (index < np.asarray(np.shape(grid))), axis=1)
    keep = np.zeros(len(index), bool)
    keep[inside] = surface_mask(grid)[tuple(index[inside].T)]
    return keep
