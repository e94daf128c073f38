"""An opt-in allocator setting for batched arenas (process-wide, so never applied silently)."""

from __future__ import annotations

import ctypes
import ctypes.util

_MALLOC_TUNED = False


def keep_freed_memory() -> bool:
    """Ask glibc's malloc to keep freed memory instead of returning it to the system.

    A step of 4096 arenas makes about a hundred temporary arrays of 64 KB (and a few of
    0.5 MB); with glibc's defaults (trim above 128 KB of free heap, mmap from 128 KB) most of
    them page-fault afresh, which costs more than their arithmetic (2.5x on the observation
    kernel, measured). This raises the trim threshold to 256 MB and fixes the mmap threshold
    at 32 MB for the process: it keeps up to that much freed memory for reuse. It changes
    the whole process's allocator, so nothing calls it for you: call it once before
    stepping many arenas (``benchmarks.perf`` and ``benchmarks.run`` do). Elsewhere than
    glibc it does nothing. Returns whether it applied.
    """
    global _MALLOC_TUNED
    if _MALLOC_TUNED:
        return True
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3  # glibc's malloc.h
    _MALLOC_TUNED = bool(mallopt(m_trim_threshold, 256 << 20)) and bool(
        mallopt(m_mmap_threshold, 32 << 20)
    )
    return _MALLOC_TUNED
