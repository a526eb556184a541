"""Run a long computation in a forked child while this process does other work.

VQF's C++ core and much of the Python glue hold the GIL, so threads do not overlap them;
a forked child shares the parent's arrays without copying them and sends back only its
result.  Warnings raised in the child are re-issued in the parent (through the parent's
filters), so a caller sees the same warnings as when the work runs here.  Where forking
is unavailable or fails, the work runs in this process when collected.
"""

from __future__ import annotations

import os
import pickle
import warnings

#: below this many samples a second process costs more than it saves
PARALLEL_SAMPLES = 200_000


def worth_forking(samples: int) -> bool:
    """Whether ``samples`` samples of work justify a child process on this machine."""
    return samples >= PARALLEL_SAMPLES and (os.cpu_count() or 1) > 1 and hasattr(os, "fork")


def start(function, *args, fork: bool = True):
    """Start ``function(*args)``; returns a callable that waits for and returns its result.

    Parameters
    ----------
    function : callable
        Returns a picklable result (arrays, tuples of arrays...).
    fork : bool
        Run it in a forked child now; False runs it in this process when collected.
    """
    if not fork or not hasattr(os, "fork"):
        return lambda: function(*args)
    read_end, write_end = os.pipe()
    try:
        pid = os.fork()
    except OSError:
        os.close(read_end)
        os.close(write_end)
        return lambda: function(*args)
    if pid == 0:  # child: compute, send (result, warnings), leave without cleanup handlers
        status = 1
        try:
            os.close(read_end)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                result = function(*args)
            raised = [(w.message, w.category) for w in caught]
            with os.fdopen(write_end, "wb") as pipe:
                pickle.dump((result, raised), pipe, protocol=pickle.HIGHEST_PROTOCOL)
            status = 0
        finally:
            os._exit(status)
    os.close(write_end)

    def collect():
        with os.fdopen(read_end, "rb") as pipe:
            data = pipe.read()
        _, status = os.waitpid(pid, 0)
        if status != 0 or not data:
            return function(*args)  # the child failed (an error, say): raise it here
        result, raised = pickle.loads(data)
        for message, category in raised:
            warnings.warn(message, category, stacklevel=2)
        return result

    return collect
