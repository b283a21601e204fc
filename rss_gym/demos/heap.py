"""Giving the memory of freed demonstrations back to the operating system.

A demonstration's camera images arrive as arrays of a few hundred kilobytes to a few megabytes.
glibc's malloc serves those from mmap at first, but raises its mmap threshold each time one is
freed, after which they come from its heap, where freed memory stays in the process: 7.7 GB after
collecting the four Tabletop suites with two 64x64 cameras, memory the benchmark's training
workers then needed. Fixing the threshold while demonstrations are collected or loaded keeps
large arrays on mmap, returned when freed.
"""

from __future__ import annotations

import ctypes
import gc
import sys
from collections.abc import Iterator
from contextlib import contextmanager

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # mallopt's parameter numbers (malloc.h)
MMAP_THRESHOLD = 128 * 1024  # glibc's default starting threshold; setting it disables the raising
MMAP_THRESHOLD_MAX = 32 * 1024 * 1024  # the most glibc raises it to on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX)
TRIM_THRESHOLD_MAX = 2 * MMAP_THRESHOLD_MAX  # glibc keeps the trim threshold at twice the mmap one


def _glibc():
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:  # not glibc (e.g. musl)
        return None
    return libc if hasattr(libc, "mallopt") and hasattr(libc, "malloc_trim") else None


@contextmanager
def large_arrays_on_mmap() -> Iterator[None]:
    """Within the block, allocations of 128 KiB and more in this process go to mmap and back to the
    OS when freed; after it, the thresholds are glibc's ceilings for its own raised ones (32 MiB to
    mmap, 64 MiB to trim), where a process's allocator settles, so that later work reuses its heap
    (left at 128 KiB, every training batch's tensors were mapped and unmapped: a state policy's
    run trained 722 s against 408 estimated). Nothing to do on other C libraries."""
    libc = _glibc()
    if libc is not None:
        libc.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)
    try:
        yield
    finally:
        if libc is not None:
            libc.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_MAX)
            libc.mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_MAX)


def release_freed_memory() -> None:
    """Collect garbage, then have glibc return its free heap pages to the OS (``malloc_trim``)."""
    gc.collect()
    libc = _glibc()
    if libc is not None:
        libc.malloc_trim(0)
