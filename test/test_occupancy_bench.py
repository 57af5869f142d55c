"""Pictures of the occupancy benchmark: bird's-eye and side views of hand-made grids."""
import numpy as np

from mono3d_ros.bench.occupancy import bev, side
from mono3d_ros.labels import SSC_PALETTE


def test_bev_shows_top_most_voxel_and_orientation():
    g = np.zeros((4, 3, 5), np.uint8)
    g[0, 0, 0] = 7      # road, near, right-most column (y = 0 is the right side: y points left)
    g[0, 0, 3] = 9      # building above it: seen from the top
    g[3, 2, 1] = 1      # far left car
    img = bev(g)
    assert img.shape == (4, 3, 3)
    assert (img[3, 2] == SSC_PALETTE[9]).all()   # bottom row = near, right column = y 0
    assert (img[0, 0] == SSC_PALETTE[1]).all()   # top row = far, left column = y max
    assert (img[1, 1] == SSC_PALETTE[0]).all()


def test_side_view_shows_first_voxel_from_the_right():
    g = np.zeros((4, 3, 5), np.uint8)
    g[2, 1, 0] = 7
    g[2, 2, 0] = 9      # hidden behind the road voxel (further left)
    img = side(g)
    assert img.shape == (5, 4, 3)
    assert (img[4, 2] == SSC_PALETTE[7]).all()   # bottom row = z 0, column = x
    assert (img[0, 2] == SSC_PALETTE[0]).all()
