"""The ``armtrack`` program keeps its imports out of the garbage collector's passes
(armtrack.core.garbage); a caller of :func:`armtrack.cli.main` keeps its collector as it
was."""

import gc
import subprocess
import sys

import pytest

from armtrack import cli

#: run the program's entry in a fresh process; print its status, then what it left the
#: collector with
_PROGRAM = """
import gc, sys
from armtrack import cli
sys.argv = ["armtrack", *sys.argv[1:]]
try:
    cli.run()
except SystemExit as exc:
    print(exc.code, gc.get_freeze_count(), gc.isenabled())
"""


def _run(*arguments: str) -> tuple[int, int, bool]:
    out = subprocess.run([sys.executable, "-c", _PROGRAM, *arguments], capture_output=True,
                         text=True, check=True).stdout.split()
    return int(out[0]), int(out[1]), out[2] == "True"


@pytest.mark.parametrize("arguments, status", [
    (["summary", "missing.tsv"], 2),  # a command that fails on its input, as one that works
    (["--version-that-is-not-an-option"], 2),  # argparse's own exit: nothing imported later
])
def test_the_program_freezes_its_imports_and_collects_again(tmp_path, arguments, status):
    code, frozen, enabled = _run(*[str(tmp_path / a) if a.endswith(".tsv") else a
                                   for a in arguments])
    assert code == status
    assert enabled
    # numpy, pandas and the package: far more than the interpreter starts with
    assert frozen > 50_000


def test_main_leaves_the_callers_collector_alone(tmp_path):
    before = gc.get_freeze_count()
    assert cli.main(["summary", str(tmp_path / "missing.tsv")]) == 2
    assert gc.isenabled()
    assert gc.get_freeze_count() == before
