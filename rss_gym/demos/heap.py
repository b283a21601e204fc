"""Giving the memory of freed demonstrations back to the operating system.

Collected episodes arrive as many arrays of a few hundred kilobytes (a demonstration's camera
images), which glibc's malloc serves from its heap once it has raised its mmap threshold; freed,
they stay in the process (7.7 GB after collecting the four suites with two 64x64 cameras), where
the benchmark's training workers then need them.
"""

from __future__ import annotations

import ctypes
import gc
import sys


def release_freed_memory() -> None:
    """Collect garbage, then have glibc return its free heap pages to the OS (``malloc_trim``);
    nothing to do on other C libraries."""
    gc.collect()
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:  # not glibc (e.g. musl)
        return
    libc.malloc_trim(0)
