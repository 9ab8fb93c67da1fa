"""How a node's process takes memory: freed numpy buffers are kept for the next array.

glibc's malloc maps each block over its mmap threshold (128 KB to start) fresh from the kernel
and hands it back when freed, so every large numpy temporary (a tick's particle arrays, a
colour field's stencil sums) is faulted in page by page, again each tick: at 20,000 particles
in flight that was most of the liquid tick (bench scale: 4.6 ms, 0.7 ms with this). Serving
blocks up to 32 MB from the heap, and keeping up to 64 MB of it when freed, reuses the pages.
"""

from __future__ import annotations

import ctypes
import ctypes.util

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # mallopt's parameters (malloc.h)
MMAP_THRESHOLD_BYTES = 32 << 20  # glibc's largest on 64-bit
TRIM_THRESHOLD_BYTES = 64 << 20


def keep_freed_memory() -> bool:
    """Set this process's malloc as the module says; whether it applied (not off glibc)."""
    try:
        mallopt = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").mallopt
    except (OSError, AttributeError):  # another C library: its own ways
        return False
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(
        mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)
    )
