"""Batches on Dask (armtrack.reports.cluster, dataset_tracking): a LocalCluster of worker
processes and a scheduler and worker started as separate processes, all on 127.0.0.1."""

import json
import math
import subprocess
import sys
import time

import pytest

from armtrack.cli import main
from armtrack.reports.cluster import LOOPBACK, run_tasks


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


def _huge_pages(_):
    import numpy as np

    return bool(np.core.multiarray._get_madvise_hugepage() if not hasattr(np, "_core")
                else np._core.multiarray._get_madvise_hugepage())


def test_the_local_clusters_workers_use_small_pages_as_the_command_does():
    # armtrack.core.memory.prefer_small_pages, for the processes armtrack starts
    outcomes = run_tasks(_huge_pages, [0, 1], ["a", "b"], jobs=2)
    assert [o.value for o in outcomes] == [False, False]


def test_local_cluster_batch_is_byte_identical_to_serial(dataset, tmp_path):
    assert main(["track", "--all", "--data", str(dataset), "--out", str(tmp_path / "serial"),
                 "--quiet"]) == 0
    assert main(["track", "--all", "--data", str(dataset), "--out", str(tmp_path / "dask"),
                 "--jobs", "2", "--quiet"]) == 0
    serial, parallel = _tree(tmp_path / "serial"), _tree(tmp_path / "dask")
    assert len(serial) == 4 and serial == parallel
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
    assert len(list((tmp_path / "out" / "sub-01").glob("*.tsv"))) == 2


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
