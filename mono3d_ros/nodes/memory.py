"""Give freed heap memory back to the operating system after each frame (glibc ``malloc_trim``).

Why: a frame allocates and frees hundreds of MB across threads (the node's worker, the executor, DDS);
glibc keeps freed chunks in per-thread arenas, so resident memory creeps up with fragmentation although
nothing leaks.  Seen: occupancy_node +93 MB over a 30-minute three-node soak; its algorithm alone, 60 frames:
454 -> 470 MB without a trim, flat at 389 MB with one after each frame.  Where the C library is not glibc
this does nothing.
"""
from __future__ import annotations

import ctypes
import ctypes.util
from functools import lru_cache
from typing import Callable


@lru_cache(maxsize=1)
def _malloc_trim() -> Callable[[int], int] | None:
    name = ctypes.util.find_library("c")
    try:
        return ctypes.CDLL(name).malloc_trim if name else None
    except (OSError, AttributeError):  # not glibc
        return None


def release_free_memory() -> bool:
    """Return the heap's free pages to the OS; ``False`` where that is not available."""
    trim = _malloc_trim()
    if trim is None:
        return False
    trim(0)
    return True
