"""PointCloud2 <-> structured arrays: every datatype, count > 1, padding, row_step, endianness, organised."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from msg_adapters.pointcloud2 import (POINTFIELD_DTYPES, numpy_to_pointcloud2, pointcloud2_to_numpy,
                                      pointcloud2_to_xyz, xyz_to_pointcloud2)

RNG = np.random.default_rng(1)


def random_points(dtype: np.dtype, shape: tuple[int, ...]) -> np.ndarray:
    raw = RNG.integers(0, 256, size=int(np.prod(shape)) * dtype.itemsize, dtype=np.uint8)
    points = raw.view(dtype).reshape(shape).copy()
    for name in dtype.names:
        if dtype[name].base.kind == "f":
            points[name] = np.nan_to_num(points[name])
    return points


def assert_points_equal(actual: np.ndarray, expected: np.ndarray) -> None:
    assert actual.dtype.names == expected.dtype.names and actual.shape == expected.shape
    for name in expected.dtype.names:
        np.testing.assert_array_equal(actual[name], expected[name], err_msg=name)


@pytest.mark.parametrize("flavor", ["rclpy", "rosbags"])
@pytest.mark.parametrize("count", [1, 3])
@pytest.mark.parametrize("datatype", sorted(POINTFIELD_DTYPES))
def test_every_datatype_round_trips(datatype: int, count: int, flavor: str) -> None:
    element = POINTFIELD_DTYPES[datatype]
    dtype = np.dtype([("x", "f4"), ("value", element, (count,)) if count > 1 else ("value", element)])
    points = random_points(dtype, (11,))
    msg = numpy_to_pointcloud2(points, flavor=flavor)
    value = [field for field in msg.fields if field.name == "value"][0]
    assert (value.datatype, value.count, value.offset) == (datatype, count, 4)
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 11, dtype.itemsize, 11 * dtype.itemsize)
    assert_points_equal(pointcloud2_to_numpy(msg), points)


@pytest.mark.parametrize("bigendian", [False, True])
def test_padded_big_endian_organised_cloud_built_by_hand(bigendian: bool) -> None:
    order = ">" if bigendian else "<"
    layout = np.dtype({"names": ["x", "intensity", "ring"], "formats": [order + "f4", order + "u2", ("u1", (2,))],
                       "offsets": [0, 6, 12], "itemsize": 16})
    height, width, row_padding = 3, 4, 8
    points = random_points(layout, (height, width))
    rows = np.hstack([points.view(np.uint8).reshape(height, -1), np.full((height, row_padding), 0xEE, np.uint8)])
    fields = [SimpleNamespace(name="ring", offset=12, datatype=2, count=2),
              SimpleNamespace(name="x", offset=0, datatype=7, count=1),
              SimpleNamespace(name="intensity", offset=6, datatype=4, count=1)]
    msg = SimpleNamespace(height=height, width=width, fields=fields, is_bigendian=bigendian, point_step=16,
                          row_step=width * 16 + row_padding, data=rows.tobytes(), is_dense=True)
    organised = pointcloud2_to_numpy(msg, keep_organised=True)
    assert organised.shape == (height, width) and organised.dtype.itemsize == 16
    for name in ("x", "intensity", "ring"):
        np.testing.assert_array_equal(organised[name], points[name])
    assert pointcloud2_to_numpy(msg).shape == (height * width,)
    again = pointcloud2_to_numpy(numpy_to_pointcloud2(organised))  # padding layout survives writing
    assert again.dtype.fields["intensity"][1] == 6 and again.dtype.itemsize == 16
    np.testing.assert_array_equal(again["ring"], points["ring"].reshape(-1, 2))


def test_little_endian_read_is_a_read_only_view() -> None:
    points = random_points(np.dtype([("x", "f4")]), (5,))
    assert not pointcloud2_to_numpy(numpy_to_pointcloud2(points)).flags.writeable


def test_xyz_with_channels_matches_the_occupancy_convention() -> None:
    xyz = RNG.normal(size=(6, 3))
    labels = np.arange(6, dtype=np.uint8)
    density = RNG.random(6).astype(np.float32)
    msg = xyz_to_pointcloud2(xyz, label=labels, density=density, flavor="rosbags")
    layout = [(f.name, f.offset, f.datatype, f.count) for f in msg.fields]
    assert layout == [("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 7, 1), ("label", 12, 2, 1), ("density", 13, 7, 1)]
    assert msg.point_step == 17 and msg.is_dense
    np.testing.assert_allclose(pointcloud2_to_xyz(msg), xyz.astype(np.float32))
    points = pointcloud2_to_numpy(msg)
    np.testing.assert_array_equal(points["label"], labels)
    np.testing.assert_array_equal(points["density"], density)


def test_organised_xyz_and_is_dense_flag() -> None:
    xyz = RNG.normal(size=(2, 3, 3)).astype(np.float32)
    xyz[1, 2, 0] = np.nan
    msg = xyz_to_pointcloud2(xyz)
    assert (msg.height, msg.width, msg.is_dense) == (2, 3, False)
    np.testing.assert_array_equal(pointcloud2_to_xyz(msg, keep_organised=True), xyz)


def test_empty_cloud() -> None:
    msg = xyz_to_pointcloud2(np.zeros((0, 3)))
    assert pointcloud2_to_xyz(msg).shape == (0, 3)


def good_message() -> SimpleNamespace:
    fields = [SimpleNamespace(name="x", offset=0, datatype=7, count=1)]
    return SimpleNamespace(height=1, width=2, fields=fields, is_bigendian=False, point_step=4, row_step=8,
                           data=bytes(8), is_dense=True)


@pytest.mark.parametrize("edit, message", [
    (lambda m: setattr(m.fields[0], "datatype", 9), "unknown datatype"),
    (lambda m: setattr(m.fields[0], "offset", 2), "beyond point_step"),
    (lambda m: setattr(m.fields[0], "count", 0), "count 0"),
    (lambda m: m.fields.append(SimpleNamespace(name="x", offset=0, datatype=2, count=1)), "unique"),
    (lambda m: setattr(m, "row_step", 7), "row_step 7 is smaller"),
    (lambda m: setattr(m, "data", bytes(9)), "expected height\\*row_step"),
    (lambda m: setattr(m, "point_step", 0), "point_step must be positive"),
    (lambda m: setattr(m, "point_step", 2**32 - 1), "exceeds"),
    (lambda m: setattr(m.fields[0], "count", 2**31), "beyond point_step"),
])
def test_bad_clouds_raise_value_error(edit, message: str) -> None:
    msg = good_message()
    edit(msg)
    with pytest.raises(ValueError, match=message):
        pointcloud2_to_numpy(msg)


def test_xyz_requires_scalar_xyz_fields() -> None:
    msg = numpy_to_pointcloud2(np.zeros(3, [("x", "f4"), ("y", "f4")]))
    with pytest.raises(ValueError, match="no scalar field"):
        pointcloud2_to_xyz(msg)


@pytest.mark.parametrize("points, message", [
    (np.zeros(3, np.float32), "structured"),
    (np.zeros(3, [("flag", "?")]), "no PointField datatype"),
    (np.zeros(3, [("m", "f4", (2, 2))]), "no PointField datatype"),
    (np.zeros(3, [("m", "f4", (0,))]), "no PointField datatype"),
])
def test_bad_arrays_raise_value_error(points: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        numpy_to_pointcloud2(points)


def test_xyz_shape_checks() -> None:
    with pytest.raises(ValueError, match="xyz must have shape"):
        xyz_to_pointcloud2(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="channel 'label'"):
        xyz_to_pointcloud2(np.zeros((4, 3)), label=np.zeros(3, np.uint8))
