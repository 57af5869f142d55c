"""std_msgs/*MultiArray <-> n-D numpy arrays (e.g. the occupancy node's dense label grid).

Layout convention of std_msgs/MultiArrayLayout: ``dim[i].size`` is the length of axis i and
``dim[i].stride`` the number of elements spanned by one step of axis i-1 (so ``dim[0].stride`` is the
total, and element ``(i, j, k)`` sits at ``data_offset + i * dim[1].stride + j * dim[2].stride + k``).
Larger strides than the dense ones (padding) are honoured on reading; writing is dense.
"""
from __future__ import annotations

import array
from typing import Any, Sequence

import numpy as np

from msg_adapters.buffers import byte_view
from msg_adapters.factory import make

MULTIARRAY_TYPES: dict[np.dtype, str] = {
    np.dtype(code): f"std_msgs/msg/{name}MultiArray" for code, name in [
        ("u1", "UInt8"), ("i1", "Int8"), ("u2", "UInt16"), ("i2", "Int16"), ("u4", "UInt32"), ("i4", "Int32"),
        ("u8", "UInt64"), ("i8", "Int64"), ("f4", "Float32"), ("f8", "Float64")]
}


def numpy_to_multiarray(values: np.ndarray, labels: Sequence[str] | None = None, flavor: str = "rclpy") -> Any:
    """The std_msgs/<Type>MultiArray matching ``values``' dtype, one layout dim per axis (``labels`` names them)."""
    values = np.asarray(values)
    msgtype = MULTIARRAY_TYPES.get(values.dtype.newbyteorder("="))
    if msgtype is None:
        raise ValueError(f"no std_msgs MultiArray holds {values.dtype} values")
    labels = [""] * values.ndim if labels is None else [str(label) for label in labels]
    if len(labels) != values.ndim:
        raise ValueError(f"{len(labels)} labels for an array of {values.ndim} dimensions")
    strides = np.cumprod(values.shape[::-1])[::-1] if values.ndim else []
    dims = [make("std_msgs/msg/MultiArrayDimension", flavor, label=label, size=int(size), stride=int(stride))
            for label, size, stride in zip(labels, values.shape, strides)]
    layout = make("std_msgs/msg/MultiArrayLayout", flavor, dim=dims, data_offset=0)
    return make(msgtype, flavor, layout=layout, data=np.ascontiguousarray(values, values.dtype.newbyteorder("=")))


def multiarray_to_numpy(msg: Any) -> np.ndarray:
    """The n-D array of a *MultiArray (1-D when the layout has no dims); ``ValueError`` if inconsistent."""
    data = _elements(msg.data)
    sizes = [int(dim.size) for dim in msg.layout.dim]
    strides = [int(dim.stride) for dim in msg.layout.dim]
    offset = int(msg.layout.data_offset)
    if not sizes:
        if not 0 <= offset <= data.size:
            raise ValueError(f"MultiArray data_offset {offset} is outside the {data.size} data elements")
        return data[offset:]
    steps = strides[1:] + [1]  # elements per step along each axis
    for axis, (size, stride, step) in enumerate(zip(sizes, strides, steps)):
        if size < 0 or stride < size * step:
            raise ValueError(f"MultiArray dim {axis} has size {size} and stride {stride}, "
                             f"needs stride >= size * {step}")
    if 0 in sizes:
        return np.zeros(sizes, data.dtype)
    last = offset + sum((size - 1) * step for size, step in zip(sizes, steps))
    if offset < 0 or last >= data.size:
        raise ValueError(f"MultiArray layout reaches element {last} but data has {data.size}")
    return np.lib.stride_tricks.as_strided(data[offset:], sizes, [step * data.itemsize for step in steps],
                                           writeable=False)


def _elements(data: Any) -> np.ndarray:
    """1-D array of a MultiArray's ``data``: ndarray (rosbags), array.array (rclpy), bytes or a list."""
    if isinstance(data, np.ndarray):
        return data.reshape(-1)
    if isinstance(data, array.array):
        return np.frombuffer(data, np.dtype(data.typecode)) if len(data) else np.zeros(0, np.dtype(data.typecode))
    if isinstance(data, (bytes, bytearray, memoryview)):
        return byte_view(data)
    try:
        elements = np.asarray(list(data)).reshape(-1)
    except (TypeError, ValueError):
        elements = None
    if elements is None or elements.dtype.kind not in "biuf":
        raise ValueError(f"MultiArray data must be a numeric sequence, got {type(data).__name__}")
    return elements
