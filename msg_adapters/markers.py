"""Meshes and point sets -> visualization_msgs/Marker (TRIANGLE_LIST, SPHERE_LIST, CUBE_LIST, DELETEALL).

Colours are given as one colour or one per vertex/point, RGB or RGBA, floats in [0, 1] or uint8; every
marker carries one colour per point (what RViz uses when ``colors`` is filled), and ``color`` holds the
mean colour for viewers that ignore per-point colours. Poses are the identity (points in header frame).
"""
from __future__ import annotations

from typing import Any, Iterable

import numpy as np

from msg_adapters.factory import make, make_many
from msg_adapters.header import convert_header

# visualization_msgs/Marker constants
CUBE_LIST, SPHERE_LIST, TRIANGLE_LIST = 6, 7, 11
ADD, DELETEALL = 0, 3

GREY = (0.7, 0.7, 0.7, 1.0)


def rgba_colors(colors: Any, count: int) -> np.ndarray:
    """(count, 4) float RGBA in [0, 1] of one colour or ``count`` colours (RGB or RGBA, float or uint8)."""
    colors = np.asarray(colors)
    if colors.dtype.kind not in "fiu":
        raise ValueError(f"colours must be numeric, got {colors.dtype}")
    scaled = colors / 255.0 if colors.dtype == np.uint8 else colors.astype(np.float64)
    if scaled.ndim == 1:
        scaled = np.broadcast_to(scaled, (count, scaled.shape[0]))
    if scaled.ndim != 2 or scaled.shape[0] != count or scaled.shape[1] not in (3, 4):
        raise ValueError(f"colours must be one RGB(A) colour or {count} of them, got shape {colors.shape}")
    if not np.isfinite(scaled).all():
        raise ValueError("colours contain NaN or inf")
    if scaled.shape[1] == 3:
        scaled = np.hstack([scaled, np.ones((count, 1))])
    return np.clip(scaled, 0.0, 1.0)


def triangle_list_marker(vertices: np.ndarray, faces: np.ndarray, colors: Any = GREY, header: Any | None = None,
                         ns: str = "", marker_id: int = 0, flavor: str = "rclpy") -> Any:
    """TRIANGLE_LIST of a mesh: 3 points per face (``vertices[faces]``), colours per vertex expanded alike."""
    vertices = finite_xyz(vertices)
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.dtype.kind not in "iu":
        raise ValueError(f"faces must be an integer (F, 3) array, got {faces.dtype} {faces.shape}")
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError(f"faces index vertices outside 0..{len(vertices) - 1}")
    corners = faces.reshape(-1)
    rgba = rgba_colors(colors, len(vertices))[corners]
    return _list_marker(TRIANGLE_LIST, vertices[corners], rgba, (1.0, 1.0, 1.0), header, ns, marker_id, flavor)


def sphere_list_marker(points: np.ndarray, diameter: float, colors: Any = GREY, header: Any | None = None,
                       ns: str = "", marker_id: int = 0, flavor: str = "rclpy") -> Any:
    """SPHERE_LIST with spheres of ``diameter`` metres at ``points`` (N, 3)."""
    points = finite_xyz(points)
    return _list_marker(SPHERE_LIST, points, rgba_colors(colors, len(points)), (diameter,) * 3, header, ns,
                        marker_id, flavor)


def cube_list_marker(points: np.ndarray, size: float, colors: Any = GREY, header: Any | None = None,
                     ns: str = "", marker_id: int = 0, flavor: str = "rclpy") -> Any:
    """CUBE_LIST with cubes of edge ``size`` metres centred at ``points`` (N, 3), e.g. voxels."""
    points = finite_xyz(points)
    return _list_marker(CUBE_LIST, points, rgba_colors(colors, len(points)), (size,) * 3, header, ns,
                        marker_id, flavor)


def delete_all_marker(header: Any | None = None, ns: str = "", flavor: str = "rclpy") -> Any:
    """A DELETEALL marker: clears every marker of ``ns`` (all namespaces if empty) before new ones."""
    return _marker(DELETEALL, header, ns, 0, flavor)


def marker_array(markers: Iterable[Any], flavor: str = "rclpy") -> Any:
    """visualization_msgs/MarkerArray holding ``markers`` (of the same flavor)."""
    return make("visualization_msgs/msg/MarkerArray", flavor, markers=list(markers))


def marker_to_numpy(msg: Any) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) and per-point RGBA colours (N, 4) of a list marker (empty colours if none given)."""
    points = np.array([(p.x, p.y, p.z) for p in msg.points], np.float64).reshape(-1, 3)
    colors = np.array([(c.r, c.g, c.b, c.a) for c in msg.colors], np.float64).reshape(-1, 4)
    return points, colors


def finite_xyz(points: np.ndarray) -> np.ndarray:
    """``points`` as float64 (N, 3) after checking shape and finiteness (else ``ValueError``)."""
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] != 3 or points.dtype.kind not in "fiu":
        raise ValueError(f"points must be a numeric (N, 3) array, got {points.dtype} {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError("points contain NaN or inf")
    return points.astype(np.float64)


def _list_marker(marker_type: int, points: np.ndarray, rgba: np.ndarray, scale: tuple[float, float, float],
                 header: Any, ns: str, marker_id: int, flavor: str) -> Any:
    if not all(np.isfinite(scale)) or min(scale) <= 0:
        raise ValueError(f"marker scale must be positive, got {scale}")
    marker = _marker(ADD, header, ns, marker_id, flavor, marker_type)
    marker.scale = make("geometry_msgs/msg/Vector3", flavor, x=float(scale[0]), y=float(scale[1]), z=float(scale[2]))
    mean = rgba.mean(axis=0) if len(rgba) else np.array(GREY)
    marker.color = make("std_msgs/msg/ColorRGBA", flavor, **dict(zip("rgba", map(float, mean))))
    marker.points = make_many("geometry_msgs/msg/Point", flavor, x=points[:, 0], y=points[:, 1], z=points[:, 2])
    marker.colors = make_many("std_msgs/msg/ColorRGBA", flavor, r=rgba[:, 0], g=rgba[:, 1], b=rgba[:, 2],
                              a=rgba[:, 3])
    return marker


def _marker(action: int, header: Any, ns: str, marker_id: int, flavor: str, marker_type: int = 0) -> Any:
    if not -(2**31) <= int(marker_id) < 2**31:
        raise ValueError(f"marker id {marker_id} does not fit int32")
    identity = make("geometry_msgs/msg/Pose", flavor, orientation=make("geometry_msgs/msg/Quaternion", flavor, w=1.0))
    return make("visualization_msgs/msg/Marker", flavor, header=convert_header(header, flavor), ns=str(ns),
                id=int(marker_id), type=marker_type, action=action, pose=identity)
