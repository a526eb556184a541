"""How a process that armtrack starts allocates its large arrays."""

from __future__ import annotations

import os


def prefer_small_pages() -> None:
    """Have numpy's large arrays use ordinary pages, unless ``NUMPY_MADVISE_HUGEPAGE`` says
    otherwise.

    numpy asks the kernel for transparent huge pages on large arrays.  Where the kernel
    compacts memory to find one on demand (``defrag=madvise``, a common default), a fresh
    array can stall: tracking 1 h at 100 Hz spent 1.5-2.4 s of system time in it on a
    2-core virtual machine, 0.4-0.5 s without it.  Only for processes armtrack owns (its
    command line, the workers of a local cluster it starts): a library does not change its
    caller's process.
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
