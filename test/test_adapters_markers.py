"""Marker builders: valid TRIANGLE_LIST / SPHERE_LIST / CUBE_LIST / DELETEALL for RViz, both flavors."""
from __future__ import annotations

import numpy as np
import pytest

from msg_adapters.header import make_header
from msg_adapters.markers import (CUBE_LIST, DELETEALL, SPHERE_LIST, TRIANGLE_LIST, cube_list_marker,
                                  delete_all_marker, marker_array, marker_to_numpy, rgba_colors, sphere_list_marker,
                                  triangle_list_marker)

FLAVORS = ["rclpy", "rosbags"]
TETRA_VERTICES = np.array([[0, 0, 1], [1, 0, 1], [0, 1, 1], [0, 0, 2]], np.float64)
TETRA_FACES = np.array([[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]])


@pytest.mark.parametrize("flavor", FLAVORS)
def test_triangle_list_expands_faces_and_vertex_colours(flavor: str) -> None:
    vertex_colors = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 255]], np.uint8)
    marker = triangle_list_marker(TETRA_VERTICES, TETRA_FACES, vertex_colors,
                                  make_header(5, "camera_optical_frame", flavor), "body", 3, flavor)
    assert (marker.type, marker.action, marker.ns, marker.id) == (TRIANGLE_LIST, 0, "body", 3)
    assert marker.header.frame_id == "camera_optical_frame"
    assert marker.pose.orientation.w == 1.0 and (marker.scale.x, marker.scale.y, marker.scale.z) == (1, 1, 1)
    points, colors = marker_to_numpy(marker)
    assert len(points) == 3 * len(TETRA_FACES) and len(points) % 3 == 0 and len(colors) == len(points)
    np.testing.assert_array_equal(points, TETRA_VERTICES[TETRA_FACES.ravel()])
    np.testing.assert_allclose(colors[:, :3], vertex_colors[TETRA_FACES.ravel()] / 255.0, rtol=1e-6)
    np.testing.assert_allclose(colors[:, 3], 1.0)


@pytest.mark.parametrize("flavor", FLAVORS)
def test_sphere_and_cube_lists(flavor: str) -> None:
    centres = np.random.default_rng(0).normal(size=(20, 3))
    spheres = sphere_list_marker(centres, 0.05, (1.0, 0.5, 0.0, 0.8), flavor=flavor)
    assert spheres.type == SPHERE_LIST and spheres.scale.x == 0.05
    points, colors = marker_to_numpy(spheres)
    np.testing.assert_allclose(points, centres)
    np.testing.assert_allclose(colors, np.tile([1.0, 0.5, 0.0, 0.8], (20, 1)), rtol=1e-6)
    assert abs(spheres.color.a - 0.8) < 1e-6
    per_voxel = np.random.default_rng(1).random((20, 3))
    cubes = cube_list_marker(centres, 0.2, per_voxel, flavor=flavor)
    assert cubes.type == CUBE_LIST and cubes.scale.z == pytest.approx(0.2)
    np.testing.assert_allclose(marker_to_numpy(cubes)[1][:, :3], per_voxel, rtol=1e-6)


@pytest.mark.parametrize("flavor", FLAVORS)
def test_delete_all_and_array(flavor: str) -> None:
    markers = [delete_all_marker(flavor=flavor), cube_list_marker(np.zeros((1, 3)), 1.0, flavor=flavor)]
    assert markers[0].action == DELETEALL
    array = marker_array(markers, flavor)
    assert [m.action for m in array.markers] == [DELETEALL, 0]


def test_empty_mesh_is_a_valid_marker() -> None:
    marker = triangle_list_marker(np.zeros((0, 3)), np.zeros((0, 3), int))
    assert len(marker.points) == 0 and len(marker.colors) == 0


def test_colour_forms() -> None:
    np.testing.assert_allclose(rgba_colors([0.2, 0.4, 0.6], 2), [[0.2, 0.4, 0.6, 1.0]] * 2)
    np.testing.assert_allclose(rgba_colors(np.array([[0, 128, 255, 255]], np.uint8), 1),
                               [[0, 128 / 255, 1, 1]])
    np.testing.assert_allclose(rgba_colors([[2.0, -1.0, 0.5]], 1), [[1.0, 0.0, 0.5, 1.0]])  # clipped


@pytest.mark.parametrize("build, message", [
    (lambda: triangle_list_marker(TETRA_VERTICES, TETRA_FACES + 1), "faces index vertices"),
    (lambda: triangle_list_marker(TETRA_VERTICES, TETRA_FACES.astype(float)), "integer \\(F, 3\\)"),
    (lambda: triangle_list_marker(TETRA_VERTICES[:, :2], TETRA_FACES), "\\(N, 3\\)"),
    (lambda: sphere_list_marker(np.full((1, 3), np.nan), 0.1), "NaN"),
    (lambda: sphere_list_marker(np.zeros((1, 3)), 0.0), "scale must be positive"),
    (lambda: cube_list_marker(np.zeros((2, 3)), 0.1, np.zeros((3, 3))), "one RGB\\(A\\) colour or 2"),
    (lambda: cube_list_marker(np.zeros((1, 3)), 0.1, [np.nan, 0, 0]), "NaN"),
    (lambda: cube_list_marker(np.zeros((1, 3)), 0.1, marker_id=2**31), "int32"),
])
def test_bad_input_raises_value_error(build, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        build()
