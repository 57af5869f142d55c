"""Stamps as integer nanoseconds, and std_msgs/Header construction for either message flavor."""
from __future__ import annotations

from typing import Any

from msg_adapters.factory import make

NS_PER_S = 1_000_000_000
_INT32 = (-(2**31), 2**31 - 1)


def stamp_to_ns(stamp: Any) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time (anything with ``sec`` and ``nanosec``)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns: int, flavor: str = "rclpy") -> Any:
    """builtin_interfaces/Time for ``ns`` nanoseconds; ``ValueError`` outside the int32 seconds range."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    if not _INT32[0] <= sec <= _INT32[1]:
        raise ValueError(f"stamp {ns} ns does not fit builtin_interfaces/Time (int32 seconds)")
    return make("builtin_interfaces/msg/Time", flavor, sec=sec, nanosec=nanosec)


def make_header(stamp_ns: int = 0, frame_id: str = "", flavor: str = "rclpy") -> Any:
    """std_msgs/Header with the given stamp (nanoseconds) and frame."""
    return make("std_msgs/msg/Header", flavor, stamp=ns_to_stamp(stamp_ns, flavor), frame_id=str(frame_id))


def convert_header(header: Any | None, flavor: str = "rclpy") -> Any:
    """A new Header of ``flavor`` equal to ``header`` (of any flavor); an empty header for ``None``."""
    if header is None:
        return make_header(flavor=flavor)
    return make_header(stamp_to_ns(header.stamp), header.frame_id, flavor)
