"""Counters a node reports on ``/diagnostics``: rates, latency, drops and skips per cause.

Pure Python and thread-safe (callbacks and the worker both count); :mod:`mono3d_ros.nodes.base` turns
:meth:`NodeStats.snapshot` into a ``diagnostic_msgs/DiagnosticStatus``.
"""
from __future__ import annotations

import threading
import time
from collections import Counter, deque
from typing import Callable


class NodeStats:
    """Frame counters plus a window of recent arrival/processing times and latencies."""

    def __init__(self, window: int = 50, clock: Callable[[], float] = time.monotonic) -> None:
        self._lock = threading.Lock()
        self._clock = clock
        self._arrivals: deque[float] = deque(maxlen=window)
        self._done: deque[float] = deque(maxlen=window)
        self._latency_s: deque[float] = deque(maxlen=window)
        self.received = 0
        self.processed = 0
        self.published = 0
        self.dropped = 0
        self.skipped: Counter[str] = Counter()

    def frame_received(self) -> None:
        with self._lock:
            self.received += 1
            self._arrivals.append(self._clock())

    def frame_dropped(self, n: int = 1) -> None:
        """A paired frame was replaced in the mailbox before the worker got to it."""
        with self._lock:
            self.dropped += n

    def frame_skipped(self, cause: str) -> None:
        """A frame was not processed because of ``cause`` (bad input, nobody subscribed, ...)."""
        with self._lock:
            self.skipped[cause] += 1

    def frame_processed(self, arrival_s: float, published: bool) -> None:
        """The worker finished a frame that arrived (monotonic) at ``arrival_s``."""
        now = self._clock()
        with self._lock:
            self.processed += 1
            self.published += int(published)
            self._done.append(now)
            self._latency_s.append(now - arrival_s)

    def snapshot(self) -> dict[str, float | int]:
        """Flat key/values with units in the key names (``latency_ms_mean``)."""
        with self._lock:
            lat = list(self._latency_s)
            out: dict[str, float | int] = {
                "frames_received": self.received,
                "frames_processed": self.processed,
                "frames_published": self.published,
                "frames_dropped": self.dropped,
                "frames_skipped": sum(self.skipped.values()),
                "input_rate_hz": _rate(self._arrivals, self._clock()),
                "processing_rate_hz": _rate(self._done, self._clock()),
                "latency_ms_mean": 1000.0 * sum(lat) / len(lat) if lat else float("nan"),
                "latency_ms_max": 1000.0 * max(lat) if lat else float("nan"),
            }
            out.update({f"skipped_{cause}": n for cause, n in sorted(self.skipped.items())})
            return out


def _rate(times: deque[float], now: float, horizon_s: float = 5.0) -> float:
    """Events per second over the recent ``horizon_s`` (0 when fewer than two events)."""
    recent = [t for t in times if now - t <= horizon_s]
    if len(recent) < 2:
        return 0.0
    span = max(recent[-1] - recent[0], 1e-9)
    return (len(recent) - 1) / span
