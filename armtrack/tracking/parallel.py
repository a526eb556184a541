"""Run a long computation in a forked child while this process does other work.

VQF's C++ core and much of the Python glue hold the GIL, so threads do not overlap them;
a forked child shares the parent's arrays without copying them and sends back only its
result.  Warnings raised in the child are re-issued in the parent (through the parent's
filters), so a caller sees the same warnings as when the work runs here.  Where forking
is unavailable or fails, the work runs in this process when collected.

:func:`start` runs one function; :class:`Staged` starts a first stage on what is known now
and finishes with arguments sent later, so a child can prepare while this process computes
what the second stage needs.
"""

from __future__ import annotations

import os
import pickle
import signal
import threading
import warnings

#: below this many samples a second process costs more than it saves
PARALLEL_SAMPLES = 200_000
#: bytes any pipe takes without a reader (POSIX guarantees at least 4096 of buffer)
SMALL_PIPE_WRITE = 4096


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
    job = Staged(function, _as_is, *args, fork=fork)
    job.send()
    return job.result


def _as_is(state):
    return state


class Staged:
    """``finish(prepare(*args), *later)`` in a forked child; ``later`` comes by :meth:`send`.

    Parameters
    ----------
    prepare, finish : callable
        The two stages; ``finish`` returns a picklable result.
    *args
        Arguments of ``prepare``, known now (the child shares them without copying).
    fork : bool
        Start a child now; False runs both stages here when the result is asked for.
    """

    def __init__(self, prepare, finish, *args, fork: bool = True):
        self._prepare, self._finish, self._args = prepare, finish, args
        self._later = None
        self._sender = None
        self._pid = None
        if not fork or not hasattr(os, "fork"):
            return
        later_read, self._later_write = os.pipe()
        self._result_read, result_write = os.pipe()
        try:
            pid = os.fork()
        except OSError:
            for fd in (later_read, self._later_write, self._result_read, result_write):
                os.close(fd)
            return
        if pid == 0:  # child: prepare, wait for the rest, finish, send (result, warnings)
            status = 1
            try:
                os.close(self._later_write)
                os.close(self._result_read)
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    state = prepare(*args)
                    with os.fdopen(later_read, "rb") as pipe:
                        later = pickle.load(pipe)
                    result = finish(state, *later)
                raised = [(w.message, w.category) for w in caught]
                with os.fdopen(result_write, "wb") as pipe:
                    pickle.dump((result, raised), pipe, protocol=pickle.HIGHEST_PROTOCOL)
                status = 0
            finally:
                os._exit(status)
        os.close(later_read)
        os.close(result_write)
        self._pid = pid

    def send(self, *later) -> None:
        """The second stage's arguments; returns at once (a thread feeds the pipe)."""
        self._later = later
        if self._pid is None:
            return
        data = pickle.dumps(later, protocol=pickle.HIGHEST_PROTOCOL)
        if len(data) <= SMALL_PIPE_WRITE:  # fits the empty pipe: no need to wait
            with os.fdopen(self._later_write, "wb") as pipe:
                pipe.write(data)
            return

        def feed():
            try:
                with os.fdopen(self._later_write, "wb") as pipe:
                    pipe.write(data)
            except OSError:  # the child is gone: result() computes here
                pass

        self._sender = threading.Thread(target=feed, daemon=True)
        self._sender.start()

    def cancel(self) -> None:
        """Give up on the result (an error on the way): the child is stopped."""
        if self._pid is None:
            return
        os.kill(self._pid, signal.SIGKILL)
        os.waitpid(self._pid, 0)
        if self._sender is not None:
            self._sender.join()  # its write fails now that the child is gone
        elif self._later is None:
            os.close(self._later_write)
        os.close(self._result_read)
        self._pid = None

    def result(self):
        """Wait for the child and return ``finish``'s result (computed here if it failed)."""
        if self._later is None:
            raise RuntimeError("send() the second stage's arguments first")
        if self._pid is None:
            return self._finish(self._prepare(*self._args), *self._later)
        if self._sender is not None:
            self._sender.join()
        with os.fdopen(self._result_read, "rb") as pipe:
            data = pipe.read()
        _, status = os.waitpid(self._pid, 0)
        self._pid = None
        if status != 0 or not data:
            return self._finish(self._prepare(*self._args), *self._later)
        result, raised = pickle.loads(data)
        for message, category in raised:
            warnings.warn(message, category, stacklevel=2)
        return result
