"""Giving the memory of freed demonstrations back to the operating system.

A demonstration's camera images arrive as arrays of a few hundred kilobytes to a few megabytes.
glibc's malloc serves those from mmap at first, but raises its mmap threshold each time one is
freed, after which they come from its heap, where freed memory stays in the process: 7.7 GB after
collecting the four Tabletop suites with two 64x64 cameras, memory the benchmark's training
workers then needed. Fixing the threshold keeps large arrays on mmap, returned when freed.
"""

from __future__ import annotations

import ctypes
import gc
import sys

M_MMAP_THRESHOLD = -3  # mallopt's parameter number (malloc.h)
MMAP_THRESHOLD = 128 * 1024  # glibc's default starting threshold; setting it disables the raising


def _glibc():
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:  # not glibc (e.g. musl)
        return None
    return libc if hasattr(libc, "mallopt") and hasattr(libc, "malloc_trim") else None


def keep_large_arrays_on_mmap() -> None:
    """From now on, allocations of 128 KiB and more in this process go to mmap and back to the OS
    when freed (glibc's ``mallopt``); nothing to do on other C libraries."""
    libc = _glibc()
    if libc is not None:
        libc.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)


def release_freed_memory() -> None:
    """Collect garbage, then have glibc return its free heap pages to the OS (``malloc_trim``)."""
    gc.collect()
    libc = _glibc()
    if libc is not None:
        libc.malloc_trim(0)
