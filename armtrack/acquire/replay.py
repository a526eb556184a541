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

from armtrack.acquire.devices import XbusStream
from armtrack.acquire.recorder import Recorder
from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.io.xbus import FINE_TICKS_PER_S, FINE_WRAP


@dataclass
class DecodedLog:
    """One raw log through the measuring stream.

    Attributes
    ----------
    path : Path
    raw : bytes
        The log as it is.
    samples : list of Sample
        Every accepted data frame, in order.
    rate : float
        Packet rate, Hz (from SampleTimeFine and the counter).
    truncated_bytes : int
        Bytes at the end that never completed a frame.
    checksum_errors : int
        Frames refused (checksum or measuring vocabulary).
    """

    path: Path
    raw: bytes
    samples: list
    rate: float
    truncated_bytes: int
    checksum_errors: int


#: timed samples the packet rate is measured on
RATE_SAMPLES = 10_000
#: bytes read from a log at a time
READ_BYTES = 1 << 20
#: s of device time fed from each log before the rows all logs have passed are written
ROUND_SECONDS = 10.0


def packet_rate(samples: list) -> float | None:
    """Packet rate, Hz, from the SampleTimeFine and PacketCounter of ``samples`` (None
    with fewer than two timed samples)."""
    timed = [s for s in samples if s.device_time is not None and s.counter is not None]
    if len(timed) < 2:
        return None
    fine = np.array([round(s.device_time * FINE_TICKS_PER_S) for s in timed], dtype=np.int64)
    counter = np.array([s.counter for s in timed], dtype=np.int64)
    steps = (np.diff(counter) % 65536)
    ticks = np.diff(fine) % FINE_WRAP
    ok = steps > 0
    return FINE_TICKS_PER_S / float(np.median(ticks[ok] / steps[ok]))


def _log_samples(path: Path, raw_copy=None):
    """The log's samples, a read at a time: yields ``(samples, stream, pending)`` per read
    (``pending``: bytes read that no frame has completed yet), the samples the end of the
    log completes last.  ``raw_copy``, a binary file, receives the bytes as they are read."""
    stream = XbusStream()
    with open(path, "rb") as handle:
        while block := handle.read(READ_BYTES):
            if raw_copy is not None:
                raw_copy.write(block)
            yield stream.feed(block, 0.0), stream, stream.parser.pending
    pending = stream.parser.pending
    yield stream.flush(0.0), stream, pending


@dataclass
class LogSummary:
    """What a first pass over a raw log finds (nothing of it kept in memory).

    Attributes
    ----------
    path : Path
    rate : float
        Packet rate, Hz (on the first :data:`RATE_SAMPLES` timed samples).
    first_time, last_time : float
        Device time of the first and last data frames, s.
    frames : int
        Data frames accepted.
    truncated_bytes : int
        Bytes at the end that never completed a frame.
    checksum_errors : int
        Frames refused (checksum or measuring vocabulary).
    increments : bool
        The device sent DeltaQ.
    """

    path: Path
    rate: float
    first_time: float
    last_time: float
    frames: int
    truncated_bytes: int
    checksum_errors: int
    increments: bool


def scan_log(path: str | Path) -> LogSummary:
    """First pass over a raw Xbus log; ArmtrackError when it holds no Xbus data frame or
    no timing to place the samples."""
    path = Path(path)
    if not path.exists():
        raise ArmtrackError(path, "file not found")
    head, frames, first, last, increments = [], 0, None, None, False
    for samples, stream, pending in _log_samples(path):
        truncated, refused = pending, stream.parser.checksum_errors  # the last read's count
        frames += len(samples)
        if len(head) < RATE_SAMPLES:
            head += samples[:RATE_SAMPLES - len(head)]
        for sample in samples:
            if sample.device_time is not None:
                first = sample.device_time if first is None else first
                last = sample.device_time
            increments = increments or sample.delta_q is not None
    size = path.stat().st_size
    if not frames:
        raise ArmtrackError(path, f"not an Xbus log: no MTData2 frame in {size} bytes")
    rate = packet_rate(head)
    if rate is None:
        raise ArmtrackError(path, "no PacketCounter and SampleTimeFine to place the samples")
    return LogSummary(path, rate, first, last, frames, truncated, refused, increments)


def decode_log(path: str | Path) -> DecodedLog:
    """Decode one raw Xbus log into memory; ArmtrackError when it holds no Xbus data frame.
    (:func:`import_xbus` streams instead: see :func:`scan_log`.)"""
    path = Path(path)
    if not path.exists():
        raise ArmtrackError(path, "file not found")
    raw = path.read_bytes()
    stream = XbusStream()
    samples = stream.feed(raw, 0.0)
    truncated = stream.parser.pending
    samples += stream.flush(0.0)
    if not samples:
        raise ArmtrackError(path, f"not an Xbus log: no MTData2 frame in {len(raw)} bytes")
    rate = packet_rate(samples[:RATE_SAMPLES])
    if rate is None:
        raise ArmtrackError(path, "no PacketCounter and SampleTimeFine to place the samples")
    return DecodedLog(path, raw, samples, rate, truncated, stream.parser.checksum_errors)


def import_xbus(logs: list[str | Path], out: str | Path, *, subject: str, task: str,
                points: list[str] | None = None, progress: bool | None = False,
                arm: str | None = None) -> Path:
    """Write BIDS-Motion from raw Xbus logs, one per sensor (upper arm first), in bounded
    memory: a first pass measures each log, the second feeds the logs to the recorder a
    few seconds of device time at a time and writes the rows every log has passed.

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
                        mag_unit="a.u.", increments=increments, arm=arm)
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
        for point, log in zip(points, scanned, strict=True):
            recorder.stats[point].checksum_errors = log.checksum_errors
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
                self._waiting, self._next = next(self._reads)[0], 0
            except StopIteration:
                self.done = True
                return
