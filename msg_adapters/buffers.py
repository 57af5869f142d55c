"""Zero-copy access to the ``data`` field of a message, whatever object holds the bytes."""
from __future__ import annotations

from typing import Any

import numpy as np


def byte_view(data: Any) -> np.ndarray:
    """1-D uint8 view of ``data`` (bytes, bytearray, array.array('B'), memoryview, uint8 ndarray or a list).

    Raises ``ValueError`` for anything that is not a sequence of bytes.
    """
    if isinstance(data, np.ndarray):
        if data.dtype != np.uint8:
            raise ValueError(f"message data must be uint8, got a {data.dtype} array")
        return data.reshape(-1)
    try:
        view = memoryview(data)
    except TypeError:
        return _from_sequence(data)
    if view.itemsize != 1:
        raise ValueError(f"message data must be bytes, got items of {view.itemsize} bytes")
    return np.frombuffer(view, np.uint8)


def _from_sequence(data: Any) -> np.ndarray:
    try:
        array = np.asarray(data, dtype=np.int64).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"message data must be a sequence of bytes, got {type(data).__name__}") from None
    if array.size and (array.min() < 0 or array.max() > 255):
        raise ValueError("message data holds values outside 0..255")
    return array.astype(np.uint8)
