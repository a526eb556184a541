"""How a process that armtrack starts allocates its large arrays."""

from __future__ import annotations

import ctypes
import os
import sys

#: glibc's mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: the largest block glibc takes from its heap rather than from mmap on 64-bit systems
#: (HEAP_MAX_SIZE / 2: larger values are refused)
HEAP_BLOCK_LIMIT = 32 * 1024 * 1024
#: free memory at the top of the heap kept for the next arrays rather than given back:
#: several of an hour's temporaries at 100 Hz, 8.6-11.5 MB each (tracking 1 h with its
#: worker peaked at 0.58 GB with 32 or 64 MB kept, 0.69 GB with 1 GB)
KEPT_FREE_MEMORY = 64 * 1024 * 1024


def own_process_memory() -> None:
    """The memory choices of a process armtrack owns (its command line, its orientation
    worker, the workers of a local cluster it starts): :func:`prefer_small_pages` and
    :func:`reuse_freed_memory`.  A library does not change its caller's process."""
    prefer_small_pages()
    reuse_freed_memory()


def prefer_small_pages() -> None:
    """Have numpy's large arrays use ordinary pages, unless ``NUMPY_MADVISE_HUGEPAGE`` says
    otherwise.

    numpy asks the kernel for transparent huge pages on large arrays.  Where the kernel
    compacts memory to find one on demand (``defrag=madvise``, a common default), a fresh
    array can stall: tracking 1 h at 100 Hz spent 1.5-2.4 s of system time in it on a
    2-core virtual machine, 0.4-0.5 s without it.
    """
    if "NUMPY_MADVISE_HUGEPAGE" in os.environ:
        return
    import numpy as np

    # private (numpy 1.x: numpy.core, 2.x: numpy._core); nothing to do where it has gone
    multiarray = getattr(getattr(np, "_core", None) or getattr(np, "core", None),
                         "multiarray", None)
    setter = getattr(multiarray, "_set_madvise_hugepage", None)
    if setter is not None:
        setter(False)


def reuse_freed_memory() -> bool:
    """Have the C library (glibc) reuse the memory of freed arrays of up to
    :data:`HEAP_BLOCK_LIMIT` bytes for the next ones, instead of giving it back to the
    kernel and faulting fresh pages in again; returns whether it was set.

    An hour's arrays at 100 Hz (8.6 MB per (N, 3)) are above glibc's starting threshold,
    so each one came from ``mmap`` and went back with ``munmap``: every new array then cost
    a page fault per 4 KiB, about 3 us each on a 2-core virtual machine.  Tracking 1 h
    faulted 12,000 fewer pages (0.04 s) with this.  Up to :data:`KEPT_FREE_MEMORY` of free
    memory is kept.  Nothing on other C libraries and systems, or where
    ``MALLOC_MMAP_THRESHOLD_`` or ``MALLOC_TRIM_THRESHOLD_`` says otherwise.
    """
    if not sys.platform.startswith("linux") or {"MALLOC_MMAP_THRESHOLD_",
                                                "MALLOC_TRIM_THRESHOLD_"} & set(os.environ):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    # musl's mallopt does nothing and answers 0, as glibc does for a refused value
    return bool(mallopt(_M_MMAP_THRESHOLD, HEAP_BLOCK_LIMIT)
                and mallopt(_M_TRIM_THRESHOLD, KEPT_FREE_MEMORY))
