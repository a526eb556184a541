"""The command line's one-thread BLAS (armtrack.core.blas_threads)."""

import os

import pytest

from armtrack import cli
from armtrack.core.blas_threads import THREAD_VARIABLES, single_threaded_blas


@pytest.fixture
def no_thread_settings(monkeypatch):
    for name in THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    return monkeypatch


def test_unset_thread_counts_become_one(no_thread_settings):
    single_threaded_blas()
    assert {name: os.environ[name] for name in THREAD_VARIABLES} == dict.fromkeys(
        THREAD_VARIABLES, "1")


def test_a_thread_count_the_user_set_is_kept(no_thread_settings):
    no_thread_settings.setenv("OPENBLAS_NUM_THREADS", "4")
    single_threaded_blas()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "4"
    assert os.environ["OMP_NUM_THREADS"] == "1"


def test_the_command_line_sets_them_for_itself_and_the_processes_it_starts(
        no_thread_settings, tmp_path):
    # a command that fails at once on its input still set them first
    assert cli.main(["summary", str(tmp_path / "missing.tsv")]) == 2
    assert all(os.environ[name] == "1" for name in THREAD_VARIABLES)
