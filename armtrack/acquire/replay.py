"""Raw Xbus byte logs (a recorder's ``sourcedata`` logs, or any MTi capture) back into
BIDS-Motion, through the decoding path of live acquisition.

Each log goes through :class:`~armtrack.acquire.devices.XbusStream` (the measuring
vocabulary's checks included) into a :class:`~armtrack.acquire.recorder.Recorder`, exactly
as a live recording's bytes do; the raw bytes are copied byte for byte into the new
dataset's ``sourcedata``.  The devices are aligned on their SampleTimeFine (a shared time
base, as synchronised MTw/MTi devices have); logs whose device times never overlap are
aligned on their first samples, with a warning.  Missing packets become NaN rows, counted
in the sidecar.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armtrack.acquire.devices import XbusStream, fine_time
from armtrack.acquire.recorder import Recorder
from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.io.xbus import FINE_TICKS_PER_S, FINE_WRAP

#: timed samples the packet rate is measured on (a device's SampleTimeFine steps by the
#: same ticks every period: a median of a thousand steps is that step)
RATE_SAMPLES = 1_000
#: bytes read from a log at a time
READ_BYTES = 1 << 20
#: bytes read at a time for a log's head: the first look stops soon after RATE_SAMPLES
HEAD_BYTES = 1 << 16
#: s of device time fed from each log before the rows all logs have passed are written
ROUND_SECONDS = 10.0


def packet_rate(samples: list) -> float | None:
    """Packet rate, Hz, from the SampleTimeFine and PacketCounter of ``samples`` (None
    with fewer than two timed samples)."""
    timed = [s for s in samples if s.device_time is not None and s.counter is not None]
    if len(timed) < 2:
        return None
    fine = np.array([fine_time(s) for s in timed], dtype=np.int64)
    counter = np.array([s.counter for s in timed], dtype=np.int64)
    steps = (np.diff(counter) % 65536)
    ticks = np.diff(fine) % FINE_WRAP
    ok = steps > 0
    return FINE_TICKS_PER_S / float(np.median(ticks[ok] / steps[ok]))


def _log_samples(path: Path, raw_copy=None, read_bytes: int | None = None):
    """The log's samples, a read of ``read_bytes`` (:data:`READ_BYTES`) at a time: yields
    ``(samples, stream, pending)`` per read (``pending``: bytes read that no frame has
    completed yet), the samples the end of the log completes last.  ``raw_copy``, a binary
    file, receives the bytes as they are read."""
    stream = XbusStream()
    with open(path, "rb") as handle:
        while block := handle.read(read_bytes or READ_BYTES):
            if raw_copy is not None:
                raw_copy.write(block)
            yield stream.feed(block, 0.0), stream, stream.parser.pending
    pending = stream.parser.pending
    yield stream.flush(0.0), stream, pending


@dataclass
class LogSummary:
    """What a first look at a raw log finds: its head and its tail decoded, nothing of it
    kept in memory (the import decodes the whole log once, as it writes it).

    Attributes
    ----------
    path : Path
    rate : float
        Packet rate, Hz (on the first :data:`RATE_SAMPLES` timed samples).
    first_time, last_time : float
        Device time of the first and last data frames, s.
    truncated_bytes : int
        Bytes at the end that never completed a frame.
    increments : bool
        The device sent DeltaQ in the head (a device's outputs are set before it measures).
    """

    path: Path
    rate: float
    first_time: float
    last_time: float
    truncated_bytes: int
    increments: bool


#: bytes at the end of a log decoded for its last sample time and a frame left incomplete
#: (about 600 frames of the recording layout)
TAIL_BYTES = 1 << 16


def _timed(samples: list) -> list:
    return [s.device_time for s in samples if s.device_time is not None]


def _tail(path: Path, start: int) -> tuple[list, int]:
    """The samples decoded from byte ``start`` to the end of the log (a stream of its own:
    it finds the frames' boundaries again), and the bytes the end left incomplete."""
    stream = XbusStream()
    with open(path, "rb") as handle:
        handle.seek(start)
        samples = stream.feed(handle.read(), 0.0)
    truncated = stream.parser.pending
    return samples + stream.flush(0.0), truncated


def scan_log(path: str | Path) -> LogSummary:
    """A first look at a raw Xbus log, its head and tail only (:class:`LogSummary`);
    ArmtrackError when it holds no Xbus data frame or no timing to place the samples."""
    path = Path(path)
    if not path.exists():
        raise ArmtrackError(path, "file not found")
    size = path.stat().st_size
    head, times, consumed = [], [], 0
    truncated, whole = 0, True
    for samples, _, pending in _log_samples(path, read_bytes=HEAD_BYTES):
        head += samples[:RATE_SAMPLES - len(head)]
        times += _timed(samples)
        truncated = pending
        consumed = min(size, consumed + HEAD_BYTES)
        if len(head) >= RATE_SAMPLES and consumed < size:
            whole = False
            break
    if not head:
        raise ArmtrackError(path, f"not an Xbus log: no MTData2 frame in {size} bytes")
    rate = packet_rate(head)
    if rate is None:
        raise ArmtrackError(path, "no PacketCounter and SampleTimeFine to place the samples")
    if not whole:
        tail, truncated = _tail(path, max(consumed, size - TAIL_BYTES))
        # a tail of no timed frame (damage at the end): its last time from the rest
        times += _timed(tail) or _timed(_tail(path, consumed)[0])
    return LogSummary(path, rate, times[0], times[-1], truncated,
                      any(s.delta_q is not None for s in head))


def import_xbus(logs: list[str | Path], out: str | Path, *, subject: str, task: str,
                points: list[str] | None = None, progress: bool | None = False,
                arm: str | None = None) -> Path:
    """Write BIDS-Motion from raw Xbus logs, one per sensor (upper arm first), in bounded
    memory: a first look at each log's head and tail measures it (:func:`scan_log`), then
    one pass feeds the logs to the recorder a few seconds of device time at a time and
    writes the rows every log has passed.

    Parameters
    ----------
    logs : list of path
        Raw Xbus byte logs.
    out : path
        Dataset folder; an existing recording there is never overwritten.
    subject, task : str
    points : list of str, optional
        Tracked point per log (``upper_arm``, ``forearm`` for two).
    progress : bool or None
        Show a progress bar (tqdm) over the recording's time; None: where stderr is a
        terminal.
    arm : {"right", "left"}, optional
        The arm, for the sidecar's ``TrackedArm``.

    Returns
    -------
    Path
        The ``_motion.tsv`` written.
    """
    from tqdm import tqdm

    if points is None:
        points = ["upper_arm", "forearm"] if len(logs) == 2 else [f"imu{i + 1}"
                                                                  for i in range(len(logs))]
    if len(points) != len(logs):
        raise ArmtrackError(None, f"{len(logs)} logs but {len(points)} point names")
    scanned = [scan_log(path) for path in logs]
    for log in scanned:
        if log.truncated_bytes:
            warnings.warn(f"{log.path}: ends inside a frame ({log.truncated_bytes} bytes "
                          "never completed); everything before it is kept", ArmtrackWarning,
                          stacklevel=2)
    rates = [log.rate for log in scanned]
    if max(rates) - min(rates) > 1e-3 * max(rates):
        raise ArmtrackError(scanned[1].path, f"packet rate {rates[1]:.4g} Hz differs from "
                            f"{scanned[0].path.name}'s {rates[0]:.4g} Hz")
    shared_clock = (max(log.first_time for log in scanned)
                    < min(log.last_time for log in scanned))
    if not shared_clock:
        warnings.warn(f"{scanned[0].path}: the devices' sample times never overlap (no shared "
                      "time base); aligned on their first samples", ArmtrackWarning,
                      stacklevel=2)
    # the devices' own increments are kept where every log carries them
    increments = all(log.increments for log in scanned)
    recorder = Recorder(Path(out), subject, task, round(rates[0], 6), list(points),
                        mag_unit="a.u.", increments=increments, arm=arm,
                        generated_by="armtrack import xbus")
    handles = recorder.open()
    status = "complete"
    try:
        feeds = [_Feed(point, log, handles[point], shared_clock, recorder)
                 for point, log in zip(points, scanned, strict=True)]
        until = min(log.first_time for log in scanned) if shared_clock else 0.0
        span = max(log.last_time - log.first_time for log in scanned)
        with tqdm(total=round(span), desc="importing", unit="s", mininterval=0.5,
                  disable=None if progress is None else not progress) as bar:
            while not all(feed.done for feed in feeds):
                until += ROUND_SECONDS
                for feed in feeds:
                    feed.add_until(until)
                recorder.commit()
                bar.update(min(ROUND_SECONDS, bar.total - bar.n))
        for point, feed in zip(points, feeds, strict=True):
            recorder.stats[point].checksum_errors = feed.checksum_errors
        if any(log.truncated_bytes for log in scanned):
            status = "complete (truncated log)"
    finally:
        recorder.close(status)
    return recorder.motion


class _Feed:
    """One log's samples handed to the recorder in order of device time."""

    def __init__(self, point, log: LogSummary, raw_copy, shared_clock: bool, recorder):
        self.point, self.recorder = point, recorder
        # host time = device time on the shared base: the recorder's offsets vanish
        self.offset = 0.0 if shared_clock else log.first_time
        self._reads = _log_samples(log.path, raw_copy)
        #: frames refused so far (checksum or measuring vocabulary)
        self.checksum_errors = 0
        self._waiting: list = []
        self._next = 0
        self.done = False

    def add_until(self, until: float) -> None:
        """Give the recorder every sample up to device time ``until`` (relative to the
        log's start without a shared clock)."""
        while True:
            while self._next < len(self._waiting):
                sample = self._waiting[self._next]
                time = sample.device_time
                if time is not None and time - self.offset > until:
                    return
                self._next += 1
                sample.host_time = (time if time is not None else 0.0) - self.offset
                self.recorder.add(self.point, sample)
            try:
                self._waiting, stream, _ = next(self._reads)
                self._next, self.checksum_errors = 0, stream.parser.checksum_errors
            except StopIteration:
                self.done = True
                return
