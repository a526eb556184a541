"""A worker of our own local Dask cluster in a process of its own, started before the cluster.

A worker process that Dask's Nanny spawns can only start once the command has imported Dask
(about 0.7 s) and built its scheduler; it then imports Dask again and the batch's task
module (about 1.5 s more) before its first task, while the worker in the command's own
process has nothing to do.  :class:`WorkerProcess` is started first thing instead, as
the command line starts (:class:`armtrack.reports.cluster.ClusterStart`): it makes its
imports while the command makes its own, then waits on its standard input for the address
of the cluster's scheduler, and joins it as a plain ``distributed.Worker`` (one thread, on
the loopback).  It is a ``subprocess`` of the same Python, so it starts alike on Linux,
macOS and Windows.

It ends when the scheduler closes it (the cluster closing), or when its standard input ends:
the process that started it closed it, or is gone; so a command that dies leaves no worker
behind.  Nothing restarts it if it dies: the scheduler gives its tasks to the other workers
(the one in the command's process among them), and the batch completes on those.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

from armtrack.core import garbage
from armtrack.core.blas_threads import single_threaded_blas
from armtrack.core.memory import own_process_memory

#: the worker's program: the package this process imports, whatever the working directory;
#: the task module, the cluster's size and this process's module search path (JSON) follow
#: as arguments
_PROGRAM = ("import sys; sys.path.insert(0, {root!r}); "
            "from armtrack.reports.worker_process import serve; serve()")

#: seconds a worker process has to end once its cluster has closed, before it is killed
END_TIMEOUT = 10.0


class WorkerProcess:
    """A Dask worker process of our own local cluster, started before the cluster exists.

    Parameters
    ----------
    task_module : str, optional
        The module of the batch's tasks, imported as the process starts (the import the
        first task would make).
    workers : int
        Workers in the cluster, this one among them: its memory limit is its share of the
        machine's memory, as :class:`distributed.LocalCluster` gives each worker.
    """

    def __init__(self, task_module: str | None = None, workers: int = 2):
        root = str(Path(__file__).resolve().parents[2])
        try:
            self._process = subprocess.Popen(
                [sys.executable, "-c", _PROGRAM.format(root=root), task_module or "",
                 str(workers), json.dumps(sys.path)], stdin=subprocess.PIPE)
        except OSError:
            self._process = None

    @property
    def alive(self) -> bool:
        return self._process is not None and self._process.poll() is None

    @property
    def pid(self) -> int | None:
        return None if self._process is None else self._process.pid

    def join(self, scheduler_address: str) -> bool:
        """Send the worker to the scheduler at ``scheduler_address`` (``tcp://host:port``);
        False if it is not running to take it."""
        if not self.alive:
            return False
        try:
            self._process.stdin.write((scheduler_address + "\n").encode())
            self._process.stdin.flush()
        except OSError:
            return False
        return True

    def close(self) -> None:
        """End the process: its input closed (it ends when it has no cluster), then killed if
        it is still there after :data:`END_TIMEOUT` s."""
        process, self._process = self._process, None
        if process is None:
            return
        try:
            process.stdin.close()
        except OSError:
            pass
        try:
            process.wait(timeout=END_TIMEOUT)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def serve() -> None:
    """The worker process's program (:class:`WorkerProcess`): Dask and the task module
    imported as armtrack's processes import (:func:`own_worker`), then a worker for the
    scheduler whose address comes on standard input, until it is closed or the input
    ends."""
    task_module, workers = sys.argv[1] or None, int(sys.argv[2])
    # the command's module search path, as multiprocessing gives the processes it spawns:
    # a task's function is found where the command found it (a notebook's own folder, say)
    parent_path = json.loads(sys.argv[3])
    sys.path[:] = parent_path + [entry for entry in sys.path if entry not in parent_path]
    # Ctrl-C reaches every process of the terminal's group: the command answers it and
    # ends this one (its input closed), which would otherwise print a traceback
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    single_threaded_blas()  # as Dask's Nanny sets it for the processes it spawns

    garbage.pause_while_importing()
    import asyncio

    import distributed  # noqa: F401  (kept out of the collector's passes with the rest)

    own_worker(task_module)

    line = sys.stdin.readline()
    if not line.strip():  # the command ended before its cluster started
        return
    threading.Thread(target=_end_with_input, daemon=True).start()
    asyncio.run(_work(line.strip(), workers))


def own_worker(task_module: str | None) -> None:
    """Make a worker process of our own local cluster a process armtrack owns, as its command
    line is (:func:`serve`): armtrack's memory choices, and the module of the batch's tasks
    imported with the garbage collector paused and then kept out of its passes
    (:mod:`armtrack.core.garbage`).  The import is the one the first task
    would make; frozen, a worker's imports are no longer walked when it ends either, which
    made closing the cluster take 0.7-0.85 s instead of 0.13-0.15 s (2 workers that had
    imported :mod:`armtrack.reports.dataset_tracking`, 3 runs each, 2026-12-24).  The
    worker in the process that started the cluster is not touched: that process is the
    caller's (a command line that made these choices for itself, or a notebook's kernel,
    whose settings are not ours to change)."""
    import importlib

    garbage.pause_while_importing()
    try:
        if task_module:
            importlib.import_module(task_module)
    except Exception:  # each task then meets the same error, and reports it as its own
        pass
    finally:
        garbage.exempt_imports()
    own_process_memory()


def _end_with_input() -> None:
    """Leave at once when standard input ends: the command that started this process is
    done with it or gone."""
    sys.stdin.read()
    os._exit(0)


async def _work(scheduler_address: str, workers: int) -> None:
    """Run a worker for ``scheduler_address`` until the scheduler closes it."""
    import logging

    import dask
    from distributed import Worker
    from distributed.worker_memory import parse_memory_limit

    from armtrack.reports.cluster import LOOPBACK, QUIET_WORKERS

    logging.getLogger("distributed").setLevel(logging.WARNING)
    dask.config.set(QUIET_WORKERS)
    limit = parse_memory_limit("auto", 1, workers, logger=logging.getLogger(__name__))
    async with Worker(scheduler_address, nthreads=1, host=LOOPBACK, memory_limit=limit,
                      dashboard=False) as worker:
        await worker.finished()
