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
from armtrack.io.xbus_measuring import FINE_TICKS_PER_S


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


def decode_log(path: str | Path) -> DecodedLog:
    """Decode one raw Xbus log; ArmtrackError when it holds no Xbus data frame."""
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
    timed = [s for s in samples if s.device_time is not None and s.counter is not None]
    if len(timed) < 2:
        raise ArmtrackError(path, "no PacketCounter and SampleTimeFine to place the samples")
    fine = np.array([round(s.device_time * FINE_TICKS_PER_S) for s in timed], dtype=np.int64)
    counter = np.array([s.counter for s in timed], dtype=np.int64)
    steps = (np.diff(counter) % 65536)
    ticks = np.diff(fine) % (1 << 32)
    ok = steps > 0
    rate = FINE_TICKS_PER_S / float(np.median(ticks[ok] / steps[ok]))
    return DecodedLog(path, raw, samples, rate, truncated, stream.parser.checksum_errors)


def import_xbus(logs: list[str | Path], out: str | Path, *, subject: str, task: str,
                points: list[str] | None = None) -> Path:
    """Write BIDS-Motion from raw Xbus logs, one per sensor (upper arm first).

    Parameters
    ----------
    logs : list of path
        Raw Xbus byte logs.
    out : path
        Dataset folder; an existing recording there is never overwritten.
    subject, task : str
    points : list of str, optional
        Tracked point per log (``upper_arm``, ``forearm`` for two).

    Returns
    -------
    Path
        The ``_motion.tsv`` written.
    """
    if points is None:
        points = ["upper_arm", "forearm"] if len(logs) == 2 else [f"imu{i + 1}"
                                                                  for i in range(len(logs))]
    if len(points) != len(logs):
        raise ArmtrackError(None, f"{len(logs)} logs but {len(points)} point names")
    decoded = [decode_log(path) for path in logs]
    for log in decoded:
        if log.truncated_bytes:
            warnings.warn(f"{log.path}: ends inside a frame ({log.truncated_bytes} bytes "
                          "never completed); everything before it is kept", ArmtrackWarning,
                          stacklevel=2)
    rates = [log.rate for log in decoded]
    if max(rates) - min(rates) > 1e-3 * max(rates):
        raise ArmtrackError(decoded[1].path, f"packet rate {rates[1]:.4g} Hz differs from "
                            f"{decoded[0].path.name}'s {rates[0]:.4g} Hz")
    spans = [(log.samples[0].device_time, log.samples[-1].device_time) for log in decoded]
    shared_clock = max(a for a, _ in spans) < min(b for _, b in spans)
    if not shared_clock:
        warnings.warn(f"{decoded[0].path}: the devices' sample times never overlap (no shared "
                      "time base); aligned on their first samples", ArmtrackWarning,
                      stacklevel=2)
    # the devices' own increments are kept where every log carries them
    increments = all(any(s.delta_q is not None for s in log.samples) for log in decoded)
    recorder = Recorder(Path(out), subject, task, round(rates[0], 6), list(points),
                        mag_unit="a.u.", increments=increments)
    handles = recorder.open()
    status = "complete"
    try:
        for point, log, (first, _) in zip(points, decoded, spans, strict=True):
            handles[point].write(log.raw)
            recorder.stats[point].checksum_errors = log.checksum_errors
            for sample in log.samples:
                # host time = device time on the shared base: the recorder's offsets vanish
                sample.host_time = sample.device_time - (0.0 if shared_clock else first)
                recorder.add(point, sample)
        if any(log.truncated_bytes for log in decoded):
            status = "complete (truncated log)"
    finally:
        recorder.close(status)
    return recorder.motion
