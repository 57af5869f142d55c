"""Surface voxels for markers: a solid block keeps its shell, the hidden interior goes."""
import numpy as np
import pytest

from mono3d_ros.occupancy.surface import surface_mask, surface_points


def test_solid_block_keeps_only_its_shell():
    grid = np.zeros((7, 7, 7), np.uint8)
    grid[1:6, 1:6, 1:6] = 3
    mask = surface_mask(grid)
    assert mask.sum() == 5 ** 3 - 3 ** 3
    assert not mask[2:5, 2:5, 2:5].any() and mask[1, 3, 3] and not mask[0, 0, 0]


def test_border_voxels_count_as_surface():
    grid = np.ones((3, 3, 3), np.uint8)
    assert surface_mask(grid).sum() == 26


def test_surface_points_selects_by_voxel_centre():
    grid = np.zeros((5, 5, 5), np.uint8)
    grid[1:4, 1:4, 1:4] = 1
    origin, size = (-1.0, 0.0, 2.0), 0.2
    index = np.argwhere(grid)
    centres = np.asarray(origin) + index * size
    keep = surface_points(grid, origin, size, centres.astype(np.float32))
    assert keep.sum() == 26 and not keep[(index == 2).all(axis=1)].any()


def test_rejects_non_3d_grid():
    with pytest.raises(ValueError, match="3-D"):
        surface_mask(np.zeros((4, 4), np.uint8))
