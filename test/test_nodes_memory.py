"""release_free_memory: freed heap chunks (fragmented, as a frame leaves them) go back to the OS."""
from __future__ import annotations

import os

from mono3d_ros.bench.soak_live import rss_mb
from mono3d_ros.nodes.memory import release_free_memory


def test_fragmented_free_heap_memory_is_returned():
    chunks = [bytearray(64 * 1024) for _ in range(3200)]  # ~200 MB below glibc's mmap threshold: heap arenas
    del chunks[::2]  # free every other one: holes the heap top cannot give back by itself
    before = rss_mb(os.getpid())
    assert release_free_memory()  # glibc on this Linux
    after = rss_mb(os.getpid())
    assert after < before - 50, (before, after)
    del chunks
