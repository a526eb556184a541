"""Two-sensor recording to BIDS-Motion that loses nothing.

- Every byte read goes to an append-only raw log first
  (``<root>/sourcedata/sub-<id>/motion/..._<point>_raw.bin``).
- The ``_channels.tsv`` and ``_motion.json`` are written before the first sample, so the
  recording is valid BIDS-Motion at any moment; ``_motion.tsv`` gets complete rows only and
  is flushed at least once a second.  Ctrl-C, an unplugged device or a crash leave valid
  files up to the last good sample; the sidecar is completed on any orderly stop.
- Rows are on one clock: each device's own sample time (Xbus SampleTimeFine, or a line's
  time column; the host's monotonic clock otherwise), shifted by the offset between the
  devices, estimated as the median of (arrival time - device time).  A sample missing from
  a device's sequence (packet-counter gap, corrupted packet) leaves a NaN row for it,
  counted in the sidecar.
- An existing recording is never overwritten.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from armtrack.acquire.devices import DeviceThread
from armtrack.core.errors import ArmtrackError
from armtrack.io import bids
from armtrack.io.arm_side import SIDE_FIELD
from armtrack.io.tsv import format_table
from armtrack.io.units import INTERNAL_UNITS

KINDS = (("ACCEL", "m/s^2"), ("GYRO", "rad/s"))
OFFSET_SAMPLES = 50  # samples per device used for the clock offset


@dataclass
class DeviceStats:
    """Per-device counters of a recording."""

    samples: int = 0
    rows_missing: int = 0
    late: int = 0
    rejected: int = 0
    checksum_errors: int = 0


@dataclass
class Recorder:
    """Record several device threads into one BIDS-Motion IMU recording.

    Parameters
    ----------
    root : path
        Dataset folder.
    subject, task : str
    rate : float
        Nominal sampling rate, Hz (rows are ``k / rate`` s).
    points : list of str
        Tracked point of each device, in order (e.g. ``["upper_arm", "forearm"]``).
    mag_unit : str
        Unit of the devices' magnetic field (``"a.u."`` for Xsens, ``"uT"`` for most MCUs).
    increments : bool
        Also record the devices' own increments (DeltaQ, DeltaV: Xsens devices configured
        with :data:`~armtrack.acquire.devices.RECORDING_OUTPUTS`), as MISC channels.
    arm : {"right", "left"}, optional
        The arm the sensors are on, for the sidecar's ``TrackedArm`` (not written if None).
    generated_by : str
        What wrote the recording, for a new dataset's ``dataset_description.json``.
    """

    root: Path
    subject: str
    task: str
    rate: float
    points: list
    mag_unit: str = "uT"
    increments: bool = False
    stats: dict = field(default_factory=dict)
    arm: str | None = None
    generated_by: str = "armtrack acquire"

    def __post_init__(self):
        self.root = Path(self.root)
        self.motion = bids.motion_path(self.root, self.subject, self.task, "imu")
        self.channels_path, self.json_path = bids.sidecar_paths(self.motion)
        raw_dir = self.root / "sourcedata" / f"sub-{self.subject}" / "motion"
        self.raw_paths = {p: raw_dir / f"{self.motion.name[:-len('_motion.tsv')]}_{p}_raw.bin"
                          for p in self.points}
        for target in (self.motion, self.channels_path, self.json_path,
                       *self.raw_paths.values()):
            if target.exists():
                raise ArmtrackError(target, "exists already; a recording is never overwritten")
        self.stats = {p: DeviceStats() for p in self.points}
        self._per_point = 9 + (7 if self.increments else 0)
        self._columns = self._per_point * len(self.points)
        self._rows_written = 0
        self._pending: dict[int, dict] = {}
        self._offsets: dict[str, float] = {}
        self._first: dict[str, list] = {p: [] for p in self.points}
        self._last_index = {p: -1 for p in self.points}
        self._t0: float | None = None
        self._row_offsets: dict[str, int] = {}
        self._status = "recording"

    # ------------------------------------------------------------------ files
    def open(self) -> dict:
        """Create the sidecars, the empty data file and the raw logs (and the dataset's
        description, where this is its first recording); returns raw handles."""
        self.motion.parent.mkdir(parents=True, exist_ok=True)
        bids.ensure_dataset_description(self.root, self.generated_by)
        rows = []
        for point in self.points:
            for kind, unit in (*KINDS, ("MAGN", self.mag_unit)):
                for comp in "xyz":
                    rows.append({"name": f"{point}_{kind.lower()}_{comp}", "component": comp,
                                 "type": kind, "tracked_point": point, "units": unit,
                                 "sampling_frequency": self.rate})
            if self.increments:
                for kind in ("DELTAQ", "DELTAV"):
                    for comp in bids.CHANNEL_KINDS[kind][1]:
                        rows.append({"name": f"{point}_{comp}", "component": comp,
                                     "type": bids.BIDS_TYPE[kind], "tracked_point": point,
                                     "units": INTERNAL_UNITS[kind],
                                     "sampling_frequency": self.rate})
        pd.DataFrame(rows).to_csv(self.channels_path, sep="\t", index=False)
        self._write_json()
        self._data = open(self.motion, "ab")
        self._last_flush = time.monotonic()
        handles = {}
        for point, path in self.raw_paths.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            handles[point] = open(path, "ab")
        self._raw = handles
        return handles

    def _write_json(self) -> None:
        meta = {
            "TaskName": self.task, "TrackingSystemName": "imu", "SamplingFrequency": self.rate,
            "RecordingDuration": self._rows_written / self.rate, "MissingValues": "n/a",
            "TrackedPointsCount": len(self.points), "RecordingStatus": self._status,
            "MissingSamples": {p: s.rows_missing for p, s in self.stats.items()},
            "ChecksumErrors": {p: s.checksum_errors for p, s in self.stats.items()},
            "RejectedSamples": {p: s.rejected + s.late for p, s in self.stats.items()},
            "SamplesReceived": {p: s.samples for p, s in self.stats.items()},
            "RawLogs": {p: str(path.relative_to(self.root)) for p, path in self.raw_paths.items()},
            "ClockOffsets": {p: float(v) for p, v in self._offsets.items()},
        }
        if self.arm is not None:
            meta[SIDE_FIELD] = self.arm
        tmp = self.json_path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(meta, indent=2) + "\n")
        tmp.replace(self.json_path)  # atomic: never a half-written sidecar

    # ------------------------------------------------------------------ rows
    @staticmethod
    def _time(sample) -> float:
        return sample.device_time if sample.device_time is not None else sample.host_time

    def _index(self, point: str, sample) -> int | None:
        """Row of a sample on the common clock (None while the clocks are being matched)."""
        if self._t0 is not None:
            # whole-row offset per device: samples at k / rate of their own clock then land
            # on rows without rounding jitter (devices are matched to +-half a sample)
            return int(round(self._time(sample) * self.rate)) + self._row_offsets[point]
        self._first[point].append(sample)
        if point not in self._offsets and len(self._first[point]) >= OFFSET_SAMPLES:
            self._offsets[point] = float(np.median(
                [s.host_time - self._time(s) for s in self._first[point]]))
        if len(self._offsets) == len(self.points):
            # time zero: the latest first sample of the devices, on the common clock
            self._t0 = max(self._time(self._first[p][0]) + self._offsets[p]
                           for p in self.points)
            self._row_offsets = {p: int(round((self._offsets[p] - self._t0) * self.rate))
                                 for p in self.points}
            buffered, self._first = self._first, {p: [] for p in self.points}
            for p, samples in buffered.items():
                for s in samples:
                    self._put(p, self._index(p, s), s)
        return None

    def _put(self, point: str, index: int, sample) -> None:
        if index < 0:
            return  # before time zero: not every device was running yet
        if index < self._rows_written:
            self.stats[point].late += 1
            return
        slot = self._pending.setdefault(index, {})
        if point in slot:  # two samples for one row: keep the first that carries values
            if _carries_values(slot[point]) or not _carries_values(sample):
                self.stats[point].rejected += 1
                return
        slot[point] = sample
        self._last_index[point] = max(self._last_index[point], index)

    def add(self, point: str, sample) -> None:
        """Take one sample of a device."""
        self.stats[point].samples += 1
        index = self._index(point, sample)
        if index is not None:
            self._put(point, index, sample)

    def commit(self, final: bool = False) -> int:
        """Write every row all devices have passed (all rows when ``final``)."""
        if not self._pending:
            return 0
        limit = (max(self._pending) + 1 if final
                 else min(self._last_index.values()))  # rows before it are complete
        if limit <= self._rows_written:
            return 0
        count = limit - self._rows_written
        block = np.full((count, self._columns), np.nan)
        for row in range(count):
            entry = self._pending.pop(self._rows_written + row, {})
            for k, point in enumerate(self.points):
                sample = entry.get(point)
                if sample is None:
                    self.stats[point].rows_missing += 1
                    continue
                first = self._per_point * k
                for j, value in enumerate((sample.acc, sample.gyr, sample.mag)):
                    if value is not None:
                        block[row, first + 3 * j:first + 3 * j + 3] = value
                if self.increments:
                    if sample.delta_q is not None:
                        block[row, first + 9:first + 13] = sample.delta_q
                    if sample.delta_v is not None:
                        block[row, first + 13:first + 16] = sample.delta_v
        # 12 decimals: float32 values round-trip exactly; a value too large for them came
        # from a corrupted frame and is dropped rather than stopping the recording
        block[~(np.abs(block) < 1e5)] = np.nan
        self._data.write(format_table(block, 12))
        self._rows_written += count
        now = time.monotonic()
        if final or now - self._last_flush >= 0.5:
            self._data.flush()
            self._write_json()
            self._last_flush = now
        return count

    def close(self, status: str = "complete") -> None:
        """Write what is left, complete the sidecar, close the files."""
        self.commit(final=True)
        self._status = status
        self._data.flush()
        self._data.close()
        for handle in self._raw.values():
            handle.close()
        self._write_json()

    @property
    def rows(self) -> int:
        return self._rows_written


def _carries_values(sample) -> bool:
    """Whether a sample holds a recorded quantity (a device's first packets may hold only
    its barometer or temperature, off the sample grid)."""
    return any(v is not None for v in (sample.acc, sample.gyr, sample.mag))


def record(recorder: Recorder, threads: list[DeviceThread], *, duration: float | None = None,
           progress: bool = True) -> str:
    """Run the device threads into the recorder until ``duration`` s, Ctrl-C or a fault.

    Returns the final status (``complete``, ``interrupted``, or the device error).
    """
    status = "complete"
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=None, unit="row", desc="recording", mininterval=0.5)
    start = time.monotonic()
    shown = ({p: 0 for p in recorder.points}, start)  # samples per device, when shown
    try:
        for thread in threads:
            thread.start()
        while True:
            time.sleep(0.05)
            for thread in threads:
                while not thread.samples.empty():
                    recorder.add(thread.point, thread.samples.get_nowait())
                recorder.stats[thread.point].checksum_errors = thread.stream.errors
            written = recorder.commit()
            if bar is not None and written:
                bar.update(written)
                if time.monotonic() - shown[1] >= 1.0:
                    shown = _show_status(bar, recorder, shown)
            dead = [t for t in threads if not t.is_alive()]
            if dead:
                status = f"stopped: {dead[0].point}: {dead[0].error or 'no more data'}"
                break
            if duration is not None and recorder.rows >= duration * recorder.rate:
                break
            if duration is not None and time.monotonic() - start > 3 * duration + 10:
                status = "stopped: devices too slow"
                break
    except KeyboardInterrupt:
        status = "interrupted"
    finally:
        for thread in threads:
            thread.stop()
        for thread in threads:
            thread.join(timeout=1.0)
            while not thread.samples.empty():
                recorder.add(thread.point, thread.samples.get_nowait())
        recorder.close(status)
        if bar is not None:
            bar.close()
    return status


def _show_status(bar, recorder: Recorder, shown: tuple) -> tuple:
    """Per device on the status line: samples/s received since last shown, rows missing,
    frames refused; returns what is now shown."""
    counts, then = shown
    now = time.monotonic()
    bar.set_postfix({
        p: f"{(s.samples - counts[p]) / (now - then):.0f}/s miss {s.rows_missing} "
           f"crc {s.checksum_errors}" for p, s in recorder.stats.items()}, refresh=False)
    return {p: s.samples for p, s in recorder.stats.items()}, now
