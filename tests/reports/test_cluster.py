"""Batches on Dask (armtrack.reports.cluster, dataset_tracking): a local cluster (a worker in
this process, the others worker processes) and a scheduler and worker started as separate
processes, all on 127.0.0.1."""

import json
import math
import socket
import subprocess
import sys
import time

import pytest

from armtrack.cli import _early_cluster, main
from armtrack.reports.cluster import (
    LOOPBACK,
    ClusterStart,
    _local_cluster,
    _stop_heartbeat,
    run_tasks,
)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    from armtrack.simulate import make_demo

    return make_demo(tmp_path_factory.mktemp("cluster") / "demo", subjects=["01", "02"],
                     tasks=("reaching", "shrugging"))


def _tree(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*.tsv"))}


@pytest.mark.parametrize("jobs", [1, 2])
def test_outcomes_in_input_order_and_a_failure_reported(jobs):
    arguments = [4.0, -1.0, 9.0, 16.0]
    outcomes = run_tasks(math.sqrt, arguments, ["a", "b", "c", "d"], jobs=jobs)
    assert [o.label for o in outcomes] == ["a", "b", "c", "d"]
    assert [o.ok for o in outcomes] == [True, False, True, True]
    assert [o.value for o in outcomes if o.ok] == [2.0, 3.0, 4.0]
    assert outcomes[1].error == "ValueError: math domain error"


def _how_the_worker_runs(_):
    import gc
    import os
    import time

    import numpy as np
    from distributed import get_worker

    time.sleep(0.2)  # long enough for both workers to be given tasks
    huge = (np.core.multiarray._get_madvise_hugepage() if not hasattr(np, "_core")
            else np._core.multiarray._get_madvise_hugepage())
    return {"process": os.getpid(), "huge_pages": bool(huge),
            "profiled": any("profile" in name for name in get_worker().periodic_callbacks),
            "frozen": gc.get_freeze_count(), "collecting": gc.isenabled(),
            "trim_threshold": os.environ.get("MALLOC_TRIM_THRESHOLD_"),
            "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS")}


def _by_process(jobs: int, tasks: int = 6) -> dict:
    """What :func:`_how_the_worker_runs` finds, by the worker process the tasks ran in."""
    outcomes = run_tasks(_how_the_worker_runs, list(range(tasks)),
                         [str(k) for k in range(tasks)], jobs=jobs)
    assert all(o.ok for o in outcomes), [o.error for o in outcomes]
    return {o.value["process"]: o.value for o in outcomes}


def _listening(pid):
    """The addresses a process listens on (TCP)."""
    import psutil

    process = psutil.Process(pid)
    connections = getattr(process, "net_connections", process.connections)(kind="tcp")
    return {c.laddr.ip for c in connections if c.status == psutil.CONN_LISTEN}


def test_one_worker_of_a_local_cluster_is_this_process_and_the_others_their_own():
    import os

    from distributed import Client

    cluster = _local_cluster(3)
    try:
        with Client(cluster) as client:
            processes = list(client.run(os.getpid).values())
            workers = client.scheduler_info()["workers"]
            listening = {pid: _listening(pid) for pid in processes}
    finally:
        cluster.close()
    # all of them on the loopback, with every socket they listen on (their HTTP servers)
    assert all(w.startswith(f"tcp://{LOOPBACK}:") for w in workers)
    assert all(addresses and addresses <= {LOOPBACK} for addresses in listening.values())
    assert len(processes) == 3 and processes.count(os.getpid()) == 1
    assert len(set(processes)) == 3
    # and tasks run in both kinds
    assert os.getpid() in _by_process(2) and len(_by_process(2)) == 2


def test_the_local_clusters_worker_processes_are_armtracks_and_this_one_is_left_alone(
        monkeypatch):
    # armtrack.core.memory.prefer_small_pages and armtrack.core.garbage for the processes
    # armtrack starts (own_worker); the caller's own process (here pytest's, elsewhere a
    # command line that chose for itself, or a notebook's kernel) keeps its settings
    import gc
    import os

    from armtrack.core.blas_threads import THREAD_VARIABLES

    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    for name in THREAD_VARIABLES:  # as in a notebook's kernel, which sets none of them
        monkeypatch.delenv(name, raising=False)
    frozen_here = gc.get_freeze_count()
    ran = _by_process(2)
    here = ran.pop(os.getpid())
    assert here["frozen"] == frozen_here and here["collecting"]
    [elsewhere] = ran.values()
    assert elsewhere["huge_pages"] is False
    # the imports frozen before the first task (none are, in a worker Dask starts), the
    # collector on again for the tasks
    assert elsewhere["frozen"] > 10_000 and elsewhere["collecting"]
    # the worker process keeps glibc's adaptive memory thresholds (Dask would set a trim
    # threshold for the processes it spawns)
    assert elsewhere["trim_threshold"] is None
    # BLAS computes in the worker's own thread, as in the processes Dask's Nanny spawns
    assert elsewhere["blas_threads"] == "1" and here["blas_threads"] is None


def _imported(module, dask_worker):
    import os
    import sys

    return os.getpid(), module in sys.modules


def test_a_worker_process_has_the_tasks_module_before_it_joins():
    # own_worker, run by our worker processes before they join the scheduler
    import os

    from distributed import Client

    cluster = _local_cluster(2, "armtrack.validation.long_validation")
    try:
        with Client(cluster) as client:
            found = dict(client.run(_imported, "armtrack.validation.long_validation").values())
    finally:
        cluster.close()
    found.pop(os.getpid())
    assert list(found.values()) == [True]


def _process_of(dask_worker):
    import os

    return os.getpid()


def _slowly(x):
    import time

    time.sleep(0.3)
    return x


def test_a_worker_process_that_dies_leaves_its_tasks_to_the_others():
    # nothing restarts one of our worker processes (armtrack.reports.worker_process): the
    # scheduler gives its tasks to the workers left, the one in this process among them
    import os

    import psutil
    from distributed import Client

    cluster = _local_cluster(2)
    try:
        with Client(cluster) as client:
            [other] = [pid for pid in client.run(_process_of).values() if pid != os.getpid()]
            futures = client.map(_slowly, range(8), pure=False)
            time.sleep(0.5)
            psutil.Process(other).kill()
            assert client.gather(futures) == list(range(8))
    finally:
        cluster.close()


def test_a_worker_process_finds_tasks_where_its_command_found_them(tmp_path, monkeypatch):
    # a task's function in a module of a folder the caller put on its path (a notebook's)
    import importlib
    import os

    from distributed import Client

    (tmp_path / "own_tasks_here.py").write_text(
        "import os, time\n\ndef where(_):\n    time.sleep(0.2)\n    return os.getpid()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    where = importlib.import_module("own_tasks_here").where
    cluster = _local_cluster(2)
    try:
        with Client(cluster) as client:
            ran = client.gather(client.map(where, range(6), pure=False))
    finally:
        cluster.close()
    assert os.getpid() in ran and len(set(ran)) == 2


@pytest.mark.parametrize("address", [None, "tcp://127.0.0.1:9"])
def test_a_worker_process_ends_with_its_input(address):
    # the command that started it closed its input, or is gone: before it sent a
    # scheduler's address, or while the worker waits for a scheduler that never answers
    from armtrack.reports.worker_process import WorkerProcess

    process = WorkerProcess("armtrack.core.garbage")
    if address:
        assert process.join(address)
    started = time.monotonic()
    process._process.stdin.close()
    assert process._process.wait(timeout=30) == 0
    assert time.monotonic() - started < 10
    process.close()
    assert not process.alive and not process.join("tcp://127.0.0.1:9")


def test_the_command_line_names_the_modules_of_its_batches_tasks():
    # what an early cluster's workers import as they start (armtrack.cli.BATCH_TASK_MODULES)
    from armtrack.cli import BATCH_TASK_MODULES
    from armtrack.reports import batch, dataset_tracking

    assert BATCH_TASK_MODULES == {"track": dataset_tracking.track_subject.__module__,
                                  "report": batch._subject_task.__module__}


def test_no_worker_of_a_local_cluster_is_profiled():
    # armtrack.reports.cluster.QUIET_WORKERS, in the worker processes and in this one
    assert [v["profiled"] for v in _by_process(2).values()] == [False, False]


@pytest.mark.parametrize("module", ["armtrack.validation.stats", "no_such_module_here"])
def test_a_worker_imports_its_tasks_module_with_the_collector_paused(module):
    # in a process of its own: freezing is for whole processes (armtrack.core.garbage)
    program = ("import gc, sys\n"
               "from armtrack.reports.worker_process import own_worker\n"
               "before = gc.get_freeze_count()\n"
               f"own_worker({module!r})\n"
               f"print(gc.get_freeze_count() > before, {module!r} in sys.modules, "
               "gc.isenabled())\n")
    result = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True,
                            check=True)
    # an unknown module is left for the tasks to report as their own error
    assert result.stdout.split() == ["True", str(module.startswith("armtrack")), "True"]


def test_the_port_dask_would_take_for_its_dashboard_may_be_busy(recwarn):
    # something else (a JupyterLab's Dask, another cluster) listens on 127.0.0.1:8787
    busy = socket.socket()
    try:
        try:
            busy.bind((LOOPBACK, 8787))
            busy.listen()
        except OSError:
            pass  # held already by something else: busy all the same
        outcomes = run_tasks(math.sqrt, [4.0, 9.0], ["a", "b"], jobs=2)
    finally:
        busy.close()
    assert [o.value for o in outcomes] == [2.0, 3.0]
    assert not [str(w.message) for w in recwarn if "already in use" in str(w.message)]


def _heartbeat_running(dask_worker):
    return dask_worker.periodic_callbacks["heartbeat"].is_running()


def test_the_workers_heartbeat_stops_before_the_cluster_closes():
    from distributed import Client

    cluster = _local_cluster(2)
    try:
        with Client(cluster) as client:
            assert list(client.run(_heartbeat_running).values()) == [True, True]
            client.run(_stop_heartbeat)
            assert list(client.run(_heartbeat_running).values()) == [False, False]
    finally:
        cluster.close()


def test_a_cluster_started_beforehand_runs_the_batch_and_closes(monkeypatch):
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    started = ClusterStart(2)
    outcomes = run_tasks(math.sqrt, [4.0, 9.0], ["a", "b"], jobs=2, cluster=started)
    assert [o.value for o in outcomes] == [2.0, 3.0]
    assert started.cluster().status.name == "closed"  # run_tasks closed it
    started.close()  # and closing again is harmless


@pytest.mark.parametrize("argv, jobs", [
    (["track", "--all", "--data", "d", "--out", "o", "--jobs", "2"], 2),
    (["report", "--all", "--data", "d", "--out", "o", "--jobs=3"], 3),
    (["track", "--all", "--data", "d", "--out", "o"], None),
    (["track", "--all", "--data", "d", "--out", "o", "--jobs", "1"], None),
    (["track", "--all", "--data", "d", "--out", "o", "--jobs", "x"], None),
    (["track", "--all", "--jobs", "2", "--scheduler", "tcp://127.0.0.1:1"], None),
    (["track", "rec.tsv", "--out", "o.tsv", "--jobs", "2"], None),
    (["validate", "--all", "--jobs", "2"], None),
])
def test_the_command_line_starts_a_cluster_early_only_for_a_local_batch(monkeypatch, argv,
                                                                        jobs):
    monkeypatch.setattr("armtrack.reports.cluster.ClusterStart", _FakeStart)
    started = _early_cluster(argv)
    assert (started.jobs if started else None) == jobs
    if started:
        from armtrack.cli import BATCH_TASK_MODULES

        assert started.task_module == BATCH_TASK_MODULES[argv[0]]


class _FakeStart:
    made = []

    def __init__(self, jobs, task_module=None):
        self.jobs, self.task_module, self.closed = jobs, task_module, False
        _FakeStart.made.append(self)

    def close(self):
        self.closed = True


def test_a_refused_batch_closes_the_cluster_it_started(dataset, tmp_path, monkeypatch):
    monkeypatch.setattr("armtrack.reports.cluster.ClusterStart", _FakeStart)
    out = tmp_path / "out"
    assert main(["track", "--all", "--data", str(dataset), "--out", str(out), "--quiet"]) == 0
    assert main(["track", "--all", "--data", str(dataset), "--out", str(out), "--jobs", "2",
                 "--quiet"]) == 2  # the outputs exist: refused before any work
    assert _FakeStart.made[-1].closed


def test_local_cluster_batch_is_byte_identical_to_serial(dataset, tmp_path):
    assert main(["track", "--all", "--data", str(dataset), "--out", str(tmp_path / "serial"),
                 "--quiet"]) == 0
    assert main(["track", "--all", "--data", str(dataset), "--out", str(tmp_path / "dask"),
                 "--jobs", "2", "--quiet"]) == 0
    serial, parallel = _tree(tmp_path / "serial"), _tree(tmp_path / "dask")
    # two subjects' two recordings: a track table and a repetitions table each
    assert len(serial) == 8 and serial == parallel
    # nothing recorded is overwritten: a second run into the same folder is refused
    assert main(["track", "--all", "--data", str(dataset), "--out",
                 str(tmp_path / "serial")]) == 2


def test_a_failing_subject_is_reported_and_the_rest_complete(dataset, tmp_path, capsys):
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(dataset, broken)
    motion = next((broken / "sub-02" / "motion").glob("*task-reaching_tracksys-imu_motion.tsv"))
    motion.write_text("not a motion table\n")
    code = main(["track", "--all", "--data", str(broken), "--out", str(tmp_path / "out"),
                 "--jobs", "2", "--quiet"])
    assert code == 1
    assert "sub-02 failed" in capsys.readouterr().out
    assert len(list((tmp_path / "out" / "sub-01").glob("*_track.tsv"))) == 2


def _start(args, log):
    return subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=log,
                            stderr=subprocess.STDOUT)


@pytest.mark.slow
def test_batch_through_a_separate_scheduler_and_worker(dataset, tmp_path):
    scheduler_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "dask.log", "w")
    processes = [_start(["scheduler", "--host", LOOPBACK, "--port", "0", "--no-dashboard",
                         "--scheduler-file", str(scheduler_file)], log)]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith(f"tcp://{LOOPBACK}:")
        processes.append(_start(["worker", "--scheduler-file", str(scheduler_file), "--host",
                                 LOOPBACK, "--nworkers", "1", "--nthreads", "1",
                                 "--no-dashboard"], log))
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(1, timeout=60)
            workers = client.scheduler_info()["workers"]
            assert all(w.startswith(f"tcp://{LOOPBACK}:") for w in workers)
        assert main(["track", "--all", "--data", str(dataset), "--out",
                     str(tmp_path / "remote"), "--scheduler", address, "--quiet"]) == 0
        assert main(["track", "--all", "--data", str(dataset), "--out",
                     str(tmp_path / "serial"), "--quiet"]) == 0
        assert _tree(tmp_path / "remote") == _tree(tmp_path / "serial")
    finally:
        for process in processes[::-1]:
            process.terminate()
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
        log.close()


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT is a POSIX signal")
def test_a_worker_process_leaves_ctrl_c_to_its_command():
    # Ctrl-C reaches the whole process group: the worker goes on until its command ends it
    import signal

    from armtrack.reports.worker_process import WorkerProcess

    process = WorkerProcess()
    time.sleep(1.0)  # past its start, into its imports or its wait for an address
    process._process.send_signal(signal.SIGINT)
    time.sleep(0.5)
    assert process.alive
    process.close()
    assert not process.alive


#: set by a task of :func:`_for_a_while` that ran to its end in this process
_RAN_TO_ITS_END = []


def _for_a_while(x):
    import time

    time.sleep(6.0)
    _RAN_TO_ITS_END.append(x)
    return x


def test_an_interrupted_batch_closes_its_cluster_quietly_at_once(monkeypatch):
    # Ctrl-C while both workers run tasks: Dask would warn of each task it cancels, and
    # wait for the one running in this process
    import logging

    import distributed

    class Shown(logging.Handler):
        records = []

        def emit(self, record):
            self.records.append(record)

    def interrupted(futures):
        time.sleep(3.0)  # the worker process up and both workers busy
        raise KeyboardInterrupt

    dask_logger = logging.getLogger("distributed")
    before, shown = dask_logger.level, Shown(logging.WARNING)
    monkeypatch.setattr(distributed, "as_completed", interrupted)
    dask_logger.addHandler(shown)
    started = ClusterStart(2)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_tasks(_for_a_while, list(range(4)), list("abcd"), jobs=2, cluster=started)
        assert started.cluster().status.name == "closed"
        assert _RAN_TO_ITS_END == []  # left to end with the process
    finally:
        dask_logger.removeHandler(shown)
        dask_logger.setLevel(before)
    assert [r.getMessage() for r in shown.records] == []
