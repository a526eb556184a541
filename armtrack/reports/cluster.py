"""Run one task per subject or recording, serially, on a local Dask cluster, or on an existing
one (``dask.distributed``), collecting each task's result or error.

``jobs`` > 1 starts a local Dask cluster of that many single-threaded workers on the loopback
interface (no dashboard): one in this process, the others processes of their own
(:func:`_local_cluster`); ``scheduler`` connects to a running
scheduler instead (``dask scheduler`` / ``dask worker``, or ``dask-jobqueue`` on SLURM/PBS,
see ``environment.md``).  A task that raises is reported with its error, and the others
complete.  Results come back in the order of the inputs, whatever the order of completion, so
that what a batch writes does not depend on how it ran.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

LOOPBACK = "127.0.0.1"

#: Dask's watching of a local cluster's workers, slowed or off for ours: the statistical
#: profiler (a stack sample of every thread each 10 ms, for the dashboard's profile page),
#: the system monitor (CPU, memory and disk every 0.5 s), the event-loop tick check (every
#: 20 ms) and the memory monitor (every 0.1 s; its limits still hold, checked each second).
#: On 2 cores they took CPU from the tasks: a 20-subject ``track --all`` on 2 workers spent
#: a median 12.0 s from its first track written to its last with them, 9.8 s without (5
#: runs each, interleaved, 2026-12-24); the same study split between two plain commands run
#: at once took about 10.3 s on its tracks (12.0 s in all, less its imports).  The
#: scheduler's ``worker-saturation`` stays at its default (1.1: a worker holds a second task
#: beside the one it runs): at 1.0, for an even end of the batch, the same study was slower
#: in 7 of 8 interleaved pairs, by a median 1.0 s (2026-12-24).
QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
}


#: seconds :func:`_local_cluster` waits for its worker processes to join, at most (they take
#: about 1.5 s); the batch runs on the workers that have
JOIN_TIMEOUT = 60.0


def _local_cluster(jobs: int, task_module: str | None = None, processes=None, *,
                   wait: bool = True):
    """A local Dask cluster of ``jobs`` single-threaded workers on the loopback: one in this
    process, ``jobs - 1`` in worker processes of our own
    (:class:`armtrack.reports.worker_process.WorkerProcess`), around a scheduler in this
    process (a :class:`distributed.SpecCluster`, the class :class:`distributed.LocalCluster`
    builds, with LocalCluster's settings otherwise).

    The command that starts the cluster would otherwise only wait for it, and a worker of
    its own is one process fewer to start and to import the tracking stack in: a
    20-subject ``track --all`` (tasks of about 0.6 s) on 2 workers took a median 8.30 s so
    (0.63 x serial), 9.22 s on two worker processes (0.65 x), 13.28 s serially (6 runs
    each, interleaved, 2026-12-24), with the same outputs.  The worker in this process runs
    its tasks in a thread of it, as ``jobs=1`` does in its main thread: a task that crashes
    the interpreter takes the batch with it, as it would serially.

    The worker processes are ours, not a Nanny's: started before Dask is imported here
    (``processes``, :class:`ClusterStart`), they import Dask and ``task_module``, the
    module of the batch's tasks, while this process does, then join the scheduler whose
    address they are sent.  A Nanny could spawn them only once this process had imported
    Dask, so the worker here waited for them: a 20-subject ``track --all`` on 2 workers
    started its first tasks 0.4-0.7 s after it could have (3 runs, 2026-12-24).  They get
    armtrack's memory choices (:func:`armtrack.reports.worker_process.own_worker`), not the
    ``MALLOC_TRIM_THRESHOLD_`` of 64 KiB Dask sets for the processes a Nanny spawns: that
    also turns off glibc's adaptive thresholds, so that a numpy-heavy task maps fresh pages
    for every large temporary (a 20-subject ``track --all`` on 2 workers: 4.3-4.7 s of
    tasks with it, 3.9-4.3 s without).

    ``wait``: return once every worker has joined (or its process has ended, or
    :data:`JOIN_TIMEOUT` has passed), else as soon as the worker in this process can take
    tasks (the others take theirs as they join).

    Nothing watches these workers (:data:`QUIET_WORKERS`): they serve one batch, with no
    dashboard to show what the watching finds.
    """
    import logging

    import dask
    from distributed import Scheduler, SpecCluster, Worker
    from distributed.worker_memory import parse_memory_limit

    from armtrack.reports.worker_process import WorkerProcess

    if processes is None:
        processes = [WorkerProcess(task_module, jobs) for _ in range(jobs - 1)]

    class OwnCluster(SpecCluster):
        """The cluster, which ends its worker processes first as it closes, as a
        SpecCluster closes its own workers before its scheduler (closed by the scheduler,
        a worker could still be sending on a stream the scheduler had closed, which the
        scheduler logged with a traceback)."""

        def close(self, timeout=None):
            for process in processes:
                process.close()
            return super().close(timeout)

    options = {"host": LOOPBACK, "nthreads": 1, "dashboard": False,
               # the worker's share of the machine's memory, as LocalCluster gives it
               "memory_limit": parse_memory_limit("auto", 1, jobs,
                                                  logger=logging.getLogger(__name__))}
    with dask.config.set(QUIET_WORKERS):
        # no dashboard; the scheduler's own HTTP server (health, metrics) on a free port of
        # the loopback, not on 8787, which another cluster or a JupyterLab may hold (Dask
        # then warns that the port is in use)
        scheduler = {"cls": Scheduler, "options": {"host": LOOPBACK, "dashboard": False,
                                                   "dashboard_address": f"{LOOPBACK}:0"}}
        try:
            cluster = OwnCluster(workers={0: {"cls": Worker, "options": options}},
                                 scheduler=scheduler, silence_logs=logging.WARN)
        except BaseException:
            for process in processes:
                process.close()
            raise
    joining = [process for process in processes if process.join(cluster.scheduler_address)]
    deadline = time.monotonic() + JOIN_TIMEOUT
    while (wait and len(cluster.scheduler.workers) < 1 + len(joining)
           and any(process.alive for process in joining) and time.monotonic() < deadline):
        time.sleep(0.02)
    return cluster


def _leave_running_tasks(cluster) -> None:
    """Close the workers of our own ``cluster`` that live in this process without waiting
    for the tasks they run (an interrupted batch): their threads end with the process.
    Closed as usual, a worker waits up to 30 s for its running task (a subject's notebooks
    on the demo: ``report --all --jobs 2`` took 29 s to end after Ctrl-C)."""
    for worker in list(cluster.workers.values()):
        try:
            cluster.sync(worker.close, executor_wait=False, timeout=5, reason="interrupted")
        except Exception:  # closing anyway, next
            pass


def _stop_heartbeat(dask_worker) -> None:
    """Stop a worker's heartbeat to the scheduler (run on our own workers once the batch is
    done, just before the cluster closes): a heartbeat in flight while the scheduler closes
    makes the worker log ``ERROR - Failed to communicate with scheduler during heartbeat``
    with a traceback (dask/distributed#7105), which reads as a failure of the batch."""
    dask_worker.periodic_callbacks["heartbeat"].stop()


class ClusterStart:
    """A local cluster starting as the command line starts: its worker processes first
    (:class:`armtrack.reports.worker_process.WorkerProcess`, before Dask is imported here),
    then Dask, then the scheduler and this process's worker in a background thread, while
    the caller imports the rest of the package and plans the batch (about a second of each
    on the development machine).  Give it to :func:`run_tasks` (``cluster``), which then
    uses and closes it; :meth:`close` ends it if it was never used.

    Parameters
    ----------
    jobs : int
        Workers (one of them in this process, :func:`_local_cluster`).
    task_module : str, optional
        The module of the batch's tasks, which the worker processes import as they start.
    """

    def __init__(self, jobs: int, task_module: str | None = None):
        from concurrent.futures import ThreadPoolExecutor

        from armtrack.reports.worker_process import WorkerProcess

        self.jobs = jobs
        processes = [WorkerProcess(task_module, jobs) for _ in range(jobs - 1)]
        # Dask imported here, before the caller goes on to import the package: imported in
        # the thread, it shared the interpreter with those imports and the cluster started
        # half a second later (a 20-subject track --all on 2 workers: first track written
        # after a median 4.1 s, against 3.7 s so; 5 runs each, interleaved)
        import distributed  # noqa: F401

        self._pool = ThreadPoolExecutor(max_workers=1)
        # the worker here takes tasks at once; the worker processes join as they are ready
        self._started = self._pool.submit(_local_cluster, jobs, task_module, processes,
                                          wait=False)
        self._pool.shutdown(wait=False)

    def cluster(self):
        """The local cluster (waits for it; raises what starting it raised)."""
        return self._started.result()

    def close(self) -> None:
        try:
            cluster = self._started.result()
        except Exception:  # it never started: nothing to close
            return
        cluster.close()


@dataclass
class TaskOutcome:
    """What one task gave.

    Attributes
    ----------
    label : str
        The task's name (a subject, a recording).
    ok : bool
        False when the task raised.
    value : object
        Its return value (None when it failed).
    error : str or None
        ``ExceptionType: message`` when it failed.
    """

    label: str
    ok: bool
    value: Any = None
    error: str | None = None


def _guarded(function: Callable, label: str, argument) -> TaskOutcome:
    """Run one task, turning an exception into a failed outcome (in the worker)."""
    try:
        return TaskOutcome(label, True, function(argument))
    except Exception as exc:  # reported per task; the batch goes on
        return TaskOutcome(label, False, None, f"{type(exc).__name__}: {exc}")


def run_tasks(function: Callable, arguments: Sequence, labels: Sequence[str], *,
              jobs: int = 1, scheduler: str | None = None,
              progress: str | None = None,
              cluster: ClusterStart | None = None) -> list[TaskOutcome]:
    """``function(argument)`` for every argument; outcomes in the order of ``arguments``.

    Parameters
    ----------
    function : callable
        A module-level function (it is pickled to the workers).
    arguments : sequence
        One argument per task (picklable).
    labels : sequence of str
        A name per task, for the outcomes and their errors.
    jobs : int
        1 runs in this process; more starts a local cluster of that many workers, one of
        them in this process (:func:`_local_cluster`).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``); overrides ``jobs``.
    progress : str, optional
        Show a progress bar (tqdm) counting the completed tasks in these units
        (e.g. ``"subject"``).
    cluster : ClusterStart, optional
        The local cluster for ``jobs`` > 1, started beforehand (used and closed here).
    """
    if len(arguments) != len(labels):
        raise ValueError("one label per task")
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(arguments), desc=f"{progress}s", unit=progress)
    try:
        return _run(function, arguments, labels, jobs, scheduler, bar, cluster)
    finally:
        if bar is not None:
            bar.close()


def _run(function, arguments, labels, jobs, scheduler, bar, started=None
         ) -> list[TaskOutcome]:
    if scheduler is None and jobs <= 1:
        outcomes = []
        for label, argument in zip(labels, arguments, strict=True):
            outcomes.append(_guarded(function, label, argument))
            if bar is not None:
                bar.update(1)
        return outcomes
    from distributed import Client, as_completed

    cluster = None
    if scheduler is None:
        cluster = (started.cluster() if started is not None and started.jobs == jobs
                   else _local_cluster(jobs, getattr(function, "__module__", None)))
    try:
        with Client(cluster if cluster is not None else scheduler) as client:
            futures = [client.submit(_guarded, function, label, argument, pure=False,
                                     key=f"armtrack-{index}-{label}")
                       for index, (label, argument) in enumerate(zip(labels, arguments,
                                                                     strict=True))]
            position = {future.key: index for index, future in enumerate(futures)}
            outcomes: list[TaskOutcome | None] = [None] * len(futures)
            for future in as_completed(futures):
                index = position[future.key]
                try:
                    outcome = future.result()
                except Exception as exc:  # the worker died or could not run it
                    outcome = TaskOutcome(labels[index], False, None,
                                          f"{type(exc).__name__}: {exc}")
                outcomes[index] = outcome
                if bar is not None:
                    bar.update(1)
            if cluster is not None:  # ours closes next (a cluster we joined lives on)
                client.run(_stop_heartbeat)
            return outcomes
    except KeyboardInterrupt:
        # the batch is abandoned: Dask's warnings about the tasks it cancels are not news
        import logging

        logging.getLogger("distributed").setLevel(logging.ERROR)
        if cluster is not None:
            _leave_running_tasks(cluster)
        raise
    finally:
        if cluster is not None:
            cluster.close()
