"""How many threads the linear-algebra libraries under numpy and scipy may start."""

from __future__ import annotations

import os

#: the variables OpenBLAS, MKL and OpenMP read when they are loaded (the same ones Dask's
#: workers set)
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")


def single_threaded_blas() -> None:
    """Have BLAS and LAPACK compute in the calling thread, unless the environment already
    says how many threads they may use.

    Only for processes armtrack owns (its command line and the processes it starts, which
    inherit the setting), and only before numpy is first imported: the libraries read it
    when they are loaded.  The command runs its own parallel work (a second process for
    the orientation filter, threads that overlap independent stages and format the output),
    and OpenBLAS's threads, which keep spinning on a core for a while after each call,
    competed with it: tracking 1 h at 100 Hz on 2 cores took 4.9 s of CPU with them and 4.3
    s without them, a median 3.62 against 3.53 s of wall time (8 runs each, interleaved;
    3.63 against 3.37 s in another 6), the same output to the byte.
    """
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
