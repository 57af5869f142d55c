"""*MultiArray <-> n-D arrays: every element type, the ROS stride convention, padding, bad layouts, CDR."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from msg_adapters.multiarray import MULTIARRAY_TYPES, multiarray_to_numpy, numpy_to_multiarray

RNG = np.random.default_rng(4)


@pytest.mark.parametrize("flavor", ["rclpy", "rosbags"])
@pytest.mark.parametrize("dtype", sorted(MULTIARRAY_TYPES, key=str))
def test_round_trip_every_type(dtype: np.dtype, flavor: str) -> None:
    values = RNG.integers(0, 100, size=(3, 4, 5)).astype(dtype)
    msg = numpy_to_multiarray(values, ["x", "y", "z"], flavor)
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [("x", 3, 60), ("y", 4, 20), ("z", 5, 5)]
    back = multiarray_to_numpy(msg)
    assert back.dtype == dtype
    np.testing.assert_array_equal(back, values)


def test_padded_layout_with_offset_built_by_hand() -> None:
    """A 2 x 3 block inside a 4-wide row buffer, starting at element 2."""
    buffer = np.arange(20, dtype=np.float32)
    dims = [SimpleNamespace(label="rows", size=2, stride=8), SimpleNamespace(label="cols", size=3, stride=4)]
    msg = SimpleNamespace(layout=SimpleNamespace(dim=dims, data_offset=2), data=buffer)
    np.testing.assert_array_equal(multiarray_to_numpy(msg), [[2, 3, 4], [6, 7, 8]])


def test_no_dims_is_one_dimensional_and_lists_are_accepted() -> None:
    msg = SimpleNamespace(layout=SimpleNamespace(dim=[], data_offset=1), data=[1, 2, 3])
    np.testing.assert_array_equal(multiarray_to_numpy(msg), [2, 3])


def test_through_cdr_both_ways() -> None:
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import UInt8MultiArray

    from mono3d_ros.bag.writer import typestore

    grid = RNG.integers(0, 16, size=(8, 4, 6)).astype(np.uint8)
    built = numpy_to_multiarray(grid, ["x", "y", "z"], "rosbags")
    received = deserialize_message(bytes(typestore().serialize_cdr(built, built.__msgtype__)), UInt8MultiArray)
    np.testing.assert_array_equal(multiarray_to_numpy(received), grid)
    back = typestore().deserialize_cdr(serialize_message(numpy_to_multiarray(grid)), "std_msgs/msg/UInt8MultiArray")
    np.testing.assert_array_equal(multiarray_to_numpy(back), grid)


@pytest.mark.parametrize("sizes, strides, offset, length, message", [
    ([2, 3], [6, 2], 0, 6, "needs stride >= size"),
    ([2, 3], [6, 3], 1, 6, "reaches element 6"),
    ([2, 3], [-6, 3], 0, 6, "needs stride"),
    ([], [], 7, 6, "data_offset 7"),
])
def test_bad_layouts(sizes: list, strides: list, offset: int, length: int, message: str) -> None:
    dims = [SimpleNamespace(label="", size=s, stride=t) for s, t in zip(sizes, strides)]
    msg = SimpleNamespace(layout=SimpleNamespace(dim=dims, data_offset=offset), data=np.zeros(length, np.uint8))
    with pytest.raises(ValueError, match=message):
        multiarray_to_numpy(msg)


def test_bad_arrays_and_data() -> None:
    with pytest.raises(ValueError, match="no std_msgs MultiArray"):
        numpy_to_multiarray(np.zeros(2, np.complex64))
    with pytest.raises(ValueError, match="2 labels"):
        numpy_to_multiarray(np.zeros((2, 2, 2)), ["a", "b"])
    with pytest.raises(ValueError, match="numeric sequence"):
        multiarray_to_numpy(SimpleNamespace(layout=SimpleNamespace(dim=[], data_offset=0), data=["a"]))
