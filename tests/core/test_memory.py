"""armtrack.core.memory: the memory choices of the processes armtrack owns."""

import os
import platform
import subprocess
import sys

import pytest

GLIBC = sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"

#: page faults of 20 rounds of two 8 MB arrays (1,953 pages each) made and freed, as a
#: pipeline's temporaries are, after one such round
FAULTS = """
import resource, sys
import numpy as np
from armtrack.core.memory import own_process_memory
own_process_memory() if sys.argv[1] == "reuse" else None
def round():
    first = np.ones(1_000_000)
    second = first + 1.0
round()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    round()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _faults(mode: str, env: dict | None = None) -> int:
    env = {**os.environ, **(env or {})}
    for name in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_"):
        env.pop(name, None)
    out = subprocess.run([sys.executable, "-c", FAULTS, mode], capture_output=True,
                         text=True, check=True, env=env)
    return int(out.stdout)


@pytest.mark.skipif(not GLIBC, reason="glibc's mallopt only")
def test_freed_arrays_are_reused_without_faulting_pages_in_again():
    # glibc gives the heap's top back to the kernel once it exceeds twice the block it last
    # freed from mmap: every round faults its arrays in again
    assert _faults("plain", {"NUMPY_MADVISE_HUGEPAGE": "0"}) > 20 * 1900
    assert _faults("reuse") < 20 * 50


@pytest.mark.skipif(not GLIBC, reason="glibc's mallopt only")
def test_a_malloc_setting_of_the_environment_is_left_as_it_is():
    out = subprocess.run([sys.executable, "-c", "from armtrack.core.memory import "
                          "reuse_freed_memory as r; print(r())"], capture_output=True,
                         text=True, check=True,
                         env={**os.environ, "MALLOC_TRIM_THRESHOLD_": "131072"})
    assert out.stdout.strip() == "False"
