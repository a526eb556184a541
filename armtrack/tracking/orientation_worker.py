"""A second process for offline VQF, so that two sensors' orientations are estimated at once.

VQF's core holds the GIL, so threads cannot share the two sensors' work, and a process
started when the work arrives spends about as long starting (a Python, numpy, vqf) as the
second sensor takes.  :class:`OrientationWorker` is started early instead, before the caller
imports the rest of the package and reads the recording: by the time the arrays exist it is
waiting for them.  It is a plain ``subprocess`` speaking over its standard input and output
(a line of JSON, then the raw float64 arrays), so it works alike on Linux, macOS and
Windows, and it runs exactly the function the calling process would
(:func:`armtrack.tracking.orientation.vqf_orientations`), so the result is the same to the
bit.  Anything that goes wrong with it (it could not start, it died, it sent something
else) makes the caller compute the sensor itself.

Measured on 1 h at 100 Hz on 2 cores (3 runs each): the two offline VQFs took 0.41-0.49 s through
the worker (arrays sent in 0.06 s) against 0.68-0.77 s in turn; on 4 h in windows, 4.8 s
against 7.9 s.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

#: the worker's program: the package this process imports, whatever the working directory
_PROGRAM = ("import sys; sys.path.insert(0, {root!r}); "
            "from armtrack.tracking.orientation_worker import serve; serve()")


def usable_cores() -> int:
    """The cores this process may run on (its affinity where the platform tells)."""
    affinity = getattr(os, "sched_getaffinity", None)
    return len(affinity(0)) if affinity else (os.cpu_count() or 1)


class OrientationWorker:
    """A process that estimates one sensor's offline VQF orientation while the caller
    estimates another's.

    Use as a context manager (or call :meth:`close`); give it to
    :func:`armtrack.tracking.pipeline.track` as ``orientation_worker``.
    """

    def __init__(self):
        root = str(Path(__file__).resolve().parents[2])
        try:
            self._process = subprocess.Popen(
                [sys.executable, "-c", _PROGRAM.format(root=root)], stdin=subprocess.PIPE,
                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        except OSError:
            self._process = None

    @classmethod
    def if_worthwhile(cls) -> OrientationWorker | None:
        """A worker where a second core can run it, else None."""
        return cls() if usable_cores() >= 2 else None

    @property
    def alive(self) -> bool:
        return self._process is not None and self._process.poll() is None

    def send(self, gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray | None, fs: float,
             midpoint: bool) -> bool:
        """Hand over one sensor's arrays ((N, 3) rad/s, m/s^2, uT or None; Hz); False if
        the worker cannot take them (the caller then computes them itself)."""
        if not self.alive:
            return False
        arrays = [np.ascontiguousarray(x, dtype=float) for x in (gyr, acc, mag)
                  if x is not None]
        if any(array.shape != (len(gyr), 3) for array in arrays):
            return False  # not what the protocol carries: the caller's own VQF says why
        head = {"rows": len(gyr), "mag": mag is not None, "fs": float(fs),
                "midpoint": bool(midpoint)}
        if not self._request(head, arrays):
            return False
        self._rows = len(gyr)
        return True

    def receive(self) -> np.ndarray | None:
        """The quaternions (N, 4) of the arrays last sent, or None if the worker failed."""
        size = self._rows * 4 * 8
        data = self._answer(size)
        if data is None:
            return None
        return np.frombuffer(data, dtype=float).reshape(self._rows, 4).copy()

    def prepare_stored(self) -> None:
        """Have the worker ready a :meth:`send_stored` request while the caller still reads
        the recording: it imports the streamed filter and runs it once on a few samples
        (the first run imports ``scipy.signal`` and warms the rest, about 1-2 s on the
        development machine, which the caller otherwise waited for after its own sensor,
        4 h at 100 Hz: 1.2-2.0 s).  Nothing is answered; a worker that is gone is left to
        :meth:`send_stored` to find."""
        if self.alive:
            self._request({"kind": "prepare stored"})

    def send_stored(self, store, columns: slice, stretches: list[slice], fs: float, out, *,
                    midpoint: bool, magnetometer: bool = True, directory=None,
                    gyro_bias: np.ndarray | None = None) -> bool:
        """Hand over a sensor of a long recording kept in a shared
        :class:`~armtrack.core.row_store.RowStore` (its ``columns``, filtered over each
        gap-free stretch by :func:`~armtrack.tracking.streamed_vqf.stored_offline_vqf`,
        ``gyro_bias`` (3,) rad/s taken off its rate, the quaternions written to the shared
        store ``out``); False if the worker cannot take it."""
        if not self.alive or store.path is None or out.path is None:
            return False
        head = {"kind": "stored", "store": str(store.path), "width": store.columns,
                "columns": [int(columns.start), int(columns.stop)],
                "stretches": [[int(s.start), int(s.stop)] for s in stretches], "fs": float(fs),
                "out": str(out.path), "midpoint": bool(midpoint),
                "magnetometer": bool(magnetometer),
                "directory": None if directory is None else str(directory),
                # floats written as repr: read back to the bit
                "gyro_bias": None if gyro_bias is None else [float(b) for b in gyro_bias]}
        return self._request(head)

    def receive_stored(self) -> bool:
        """Whether the worker filtered the sensor last sent with :meth:`send_stored`."""
        return self._answer(0) is not None

    def _request(self, head: dict, arrays=()) -> bool:
        """Write a request (a JSON line, then the arrays' bytes); False if the worker is
        gone (it is then closed)."""
        try:
            self._process.stdin.write((json.dumps(head) + "\n").encode())
            for array in arrays:
                self._process.stdin.write(memoryview(array).cast("B"))
            self._process.stdin.flush()
        except OSError:
            self.close()
            return False
        return True

    def _answer(self, size: int) -> bytes | None:
        """The ``size`` bytes that follow the worker's ``ok`` line, or None if it failed
        (it is then closed)."""
        try:
            answer = json.loads(self._process.stdout.readline() or b"{}")
            if not answer.get("ok"):
                raise OSError(answer.get("error", "no answer"))
            data = self._process.stdout.read(size) if size else b""
            if len(data) != size:
                raise OSError("short answer")
        except (OSError, ValueError):
            self.close()
            return None
        return data

    def close(self) -> None:
        """End the worker (it exits when its input closes)."""
        process, self._process = self._process, None
        if process is None:
            return
        try:
            process.stdin.close()
            process.wait(timeout=5)
        except (OSError, subprocess.TimeoutExpired):
            process.kill()
            process.wait()
        finally:
            process.stdout.close()

    def __enter__(self) -> OrientationWorker:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def serve() -> None:
    """The worker's loop: read a request from standard input, answer on standard output,
    until the input closes."""
    from armtrack.core import garbage
    from armtrack.core.memory import own_process_memory

    # a process armtrack owns, as the command that started it
    garbage.pause_while_importing()
    own_process_memory()
    # imported while the caller imports and reads, not once its arrays have arrived
    import armtrack.tracking.orientation  # noqa: F401

    garbage.exempt_imports()

    source, sink = sys.stdin.buffer, sys.stdout.buffer
    while True:
        line = source.readline()
        if not line:
            return
        head = json.loads(line)
        if head.get("kind") == "stored":
            _respond(sink, _filter_stored, head)
            continue
        if head.get("kind") == "prepare stored":
            _prepare_stored()
            continue
        rows = head["rows"]
        arrays = []
        for _ in range(3 if head["mag"] else 2):
            data = source.read(rows * 3 * 8)
            if len(data) != rows * 3 * 8:
                return
            arrays.append(np.frombuffer(data, dtype=float).reshape(rows, 3))
        if not head["mag"]:
            arrays.append(None)
        _respond(sink, _filter_arrays, head, arrays)


def _filter_arrays(head: dict, arrays: list) -> memoryview:
    """An in-memory request: the quaternions' bytes."""
    from armtrack.tracking.orientation import vqf_orientations

    (quat,) = vqf_orientations([tuple(arrays)], head["fs"], midpoint=head["midpoint"])
    return memoryview(np.ascontiguousarray(quat, dtype=float)).cast("B")


def _respond(sink, work, *arguments) -> None:
    """Run ``work(*arguments)`` and say on ``sink`` whether it went well, then the bytes it
    returned (if any)."""
    try:
        payload = work(*arguments)
    except Exception as exc:  # the caller does the work itself and sees the error there
        sink.write((json.dumps({"ok": False, "error": str(exc)}) + "\n").encode())
    else:
        sink.write(b'{"ok": true}\n')
        if payload:
            sink.write(payload)
    sink.flush()


def _prepare_stored() -> None:
    """A ``prepare stored`` request: the streamed filter imported and run once on a short
    still recording, so that the ``stored`` request that follows finds it warm."""
    from armtrack.core import garbage
    from armtrack.tracking.streamed_vqf import streamed_offline_vqf

    garbage.pause_while_importing()
    try:
        still = np.zeros((64, 3))
        gravity = np.tile([0.0, 0.0, 9.81], (64, 1))
        field = np.tile([20.0, 0.0, -40.0], (64, 1))
        streamed_offline_vqf(lambda rows: (still[rows], gravity[rows], field[rows]),
                             slice(0, 64), 100.0, lambda first, quats: None, chunk_rows=32)
    except Exception:  # the stored request meets the same error, and reports it
        pass
    finally:
        garbage.exempt_imports()


def _filter_stored(head: dict) -> None:
    """A ``stored`` request: one sensor of a shared row store, filtered stretch by stretch."""
    from armtrack.core.row_store import RowStore
    from armtrack.tracking.streamed_vqf import Workspace, stored_offline_vqf

    store = RowStore.attach(head["store"], head["width"])
    out = RowStore.attach(head["out"], 4)
    workspace = Workspace(head["directory"])
    try:
        stored_offline_vqf(store, slice(*head["columns"]),
                           [slice(a, b) for a, b in head["stretches"]], head["fs"], out,
                           midpoint=head["midpoint"], magnetometer=head["magnetometer"],
                           workspace=workspace,
                           gyro_bias=None if head.get("gyro_bias") is None
                           else np.asarray(head["gyro_bias"], dtype=float))
        out.flush()
    finally:
        workspace.close()
        out.close()
        store.close()
