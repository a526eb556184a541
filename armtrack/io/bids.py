"""BIDS-Motion reading and writing (BIDS 1.9+ motion datatype).

Layout: ``<root>/sub-<id>/motion/sub-<id>_task-<task>_tracksys-<sys>_motion.tsv`` (no
header, one column per row of ``_channels.tsv``), ``_channels.tsv`` (name, component, type,
tracked_point, units[, sampling_frequency]) and ``_motion.json`` (SamplingFrequency,
TaskName, TrackingSystemName, ...).  The reader honours the units and the channel order
given in ``_channels.tsv`` and converts to internal SI units (see :mod:`armtrack.io.units`).
Row ``k`` of a recording holds the values at time ``k / SamplingFrequency`` s.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from armtrack.core.errors import ArmtrackError
from armtrack.io.tsv import column_decimals, format_table, iter_table
from armtrack.io.units import INTERNAL_UNITS, unit_factor

#: ``_motion.json`` field saying how an IMU recording's rates relate to their rows:
#: ``instant`` (the rate at the row's time) or ``interval`` (the mean over the period ending
#: there)
SAMPLE_TIMING_FIELD = "SampleTiming"

__all__ = [
    "TrackedPoint",
    "Recording",
    "read_motion",
    "iter_motion",
    "count_rows",
    "motion_duration",
    "write_motion",
    "motion_path",
    "sidecar_paths",
    "read_participants",
    "write_participants",
    "write_dataset_description",
    "ensure_dataset_description",
    "find_recordings",
    "parse_entities",
]

#: attribute of :class:`TrackedPoint` for each channel type, and its components in order
CHANNEL_KINDS = {
    "ACCEL": ("acc", ("x", "y", "z")),
    "GYRO": ("gyr", ("x", "y", "z")),
    "MAGN": ("mag", ("x", "y", "z")),
    "POS": ("pos", ("x", "y", "z")),
    "ORNT": ("quat", ("quat_w", "quat_x", "quat_y", "quat_z")),
    # a device's own increments over each sample period: BIDS has no type for them, so they
    # are MISC channels told apart by their components
    "DELTAQ": ("delta_q", ("delta_q_w", "delta_q_x", "delta_q_y", "delta_q_z")),
    "DELTAV": ("delta_v", ("delta_v_x", "delta_v_y", "delta_v_z")),
}
#: the BIDS channel type each internal kind is written as
BIDS_TYPE = {"DELTAQ": "MISC", "DELTAV": "MISC"}
_REQUIRED_CHANNEL_COLUMNS = ("name", "component", "type", "tracked_point", "units")
_NA_STRINGS = ("n/a", "NaN", "nan", "NA", "")
#: significant digits written, relative to each column's largest value (float64 keeps ~16)
_SIGNIFICANT_DIGITS = 12


@dataclass
class TrackedPoint:
    """The signals of one tracked point (an IMU or an optical marker), internal SI units.

    Attributes
    ----------
    name : str
        ``tracked_point`` label, e.g. ``"upper_arm"``, ``"forearm"``, ``"wrist_centre"``.
    acc : ndarray, shape (N, 3) or None
        Specific force in the sensor frame, m/s^2 (reads +9.81 on the up axis at rest).
    gyr : ndarray, shape (N, 3) or None
        Angular rate in the sensor frame, rad/s.
    mag : ndarray, shape (N, 3) or None
        Magnetic field in the sensor frame, uT.
    pos : ndarray, shape (N, 3) or None
        Position in the tracking system's frame, m (NaN where occluded).
    quat : ndarray, shape (N, 4) or None
        Orientation ``(w, x, y, z)``, sensor to world.
    delta_q : ndarray, shape (N, 4) or None
        The device's orientation increment over the sample period ending at each row
        ``(w, x, y, z)``, sensor frame at the period's start to its end (Xsens DeltaQ,
        integrated at the device's internal rate).
    delta_v : ndarray, shape (N, 3) or None
        The device's integral of the specific force over that period, m/s, sensor frame
        (Xsens DeltaV).
    """

    name: str
    acc: np.ndarray | None = None
    gyr: np.ndarray | None = None
    mag: np.ndarray | None = None
    pos: np.ndarray | None = None
    quat: np.ndarray | None = None
    delta_q: np.ndarray | None = None
    delta_v: np.ndarray | None = None

    def kinds(self) -> list[str]:
        """Channel types present, e.g. ``["ACCEL", "GYRO"]``."""
        return [t for t, (attr, _) in CHANNEL_KINDS.items() if getattr(self, attr) is not None]


@dataclass
class Recording:
    """One BIDS-Motion recording (one tracking system, one task, one subject).

    Attributes
    ----------
    sampling_frequency : float
        Hz; row ``k`` is at time ``k / sampling_frequency`` s.
    points : dict of str to TrackedPoint
        Signals per tracked point, in internal SI units.
    task : str
        BIDS task label, e.g. ``"reaching"``.
    tracking_system : str
        BIDS ``tracksys`` label, e.g. ``"imu"`` or ``"optical"``.
    subject : str or None
        Subject label without ``sub-``.
    metadata : dict
        Remaining ``_motion.json`` content.
    path : Path or None
        The ``_motion.tsv`` read from, if any.
    timestamps : ndarray, shape (N,), or None
        Time column of the file (a LATENCY channel), s, when it has one.
    """

    sampling_frequency: float
    points: dict[str, TrackedPoint]
    task: str = "unknown"
    tracking_system: str = "imu"
    subject: str | None = None
    metadata: dict = field(default_factory=dict)
    path: Path | None = None
    timestamps: np.ndarray | None = None

    @property
    def n_samples(self) -> int:
        """Number of rows (samples)."""
        for point in self.points.values():
            for kind in point.kinds():
                return len(getattr(point, CHANNEL_KINDS[kind][0]))
        return 0

    @property
    def time(self) -> np.ndarray:
        """Sample times, s, shape (N,): ``k / sampling_frequency``."""
        return np.arange(self.n_samples) / self.sampling_frequency

    @property
    def duration(self) -> float:
        """Duration covered by the samples, s (``N / sampling_frequency``)."""
        return self.n_samples / self.sampling_frequency

    def point(self, name: str, *kinds: str) -> TrackedPoint:
        """The tracked point ``name``, requiring the channel types ``kinds``.

        Raises
        ------
        ArmtrackError
            Naming the file when the point or one of the channel types is missing.
        """
        source = self.path or "recording"
        if name not in self.points:
            raise ArmtrackError(source, f"no tracked point {name!r} "
                                f"(has: {', '.join(sorted(self.points)) or 'none'})")
        point = self.points[name]
        missing = [k for k in kinds if getattr(point, CHANNEL_KINDS[k][0]) is None]
        if missing:
            raise ArmtrackError(source, f"tracked point {name!r} has no {'/'.join(missing)} "
                                "channels")
        return point


def sidecar_paths(motion_tsv: str | Path) -> tuple[Path, Path]:
    """``(_channels.tsv, _motion.json)`` belonging to a ``_motion.tsv`` path."""
    motion_tsv = Path(motion_tsv)
    stem = motion_tsv.name
    if not stem.endswith("_motion.tsv"):
        raise ArmtrackError(motion_tsv, "not a BIDS-Motion file (name must end in _motion.tsv)")
    base = stem[: -len("_motion.tsv")]
    return motion_tsv.with_name(base + "_channels.tsv"), motion_tsv.with_name(base + "_motion.json")


def dataset_root(motion_tsv: str | Path) -> Path:
    """The dataset folder of a recording: ``<root>/sub-<id>/motion/<file>`` (for a file
    fewer than two folders deep, the topmost folder it has: a recording outside a dataset,
    whose ``participants.tsv`` is then looked for there and not found)."""
    parents = Path(motion_tsv).resolve().parents
    return parents[min(2, len(parents) - 1)]


def parse_entities(path: str | Path) -> dict[str, str]:
    """BIDS entities of a file name, e.g. ``{"sub": "01", "task": "reaching", ...}``."""
    return dict(re.findall(r"([a-zA-Z]+)-([a-zA-Z0-9]+)(?=_)", Path(path).name))


def motion_path(root: str | Path, subject: str, task: str, tracking_system: str) -> Path:
    """``<root>/sub-<subject>/motion/sub-<subject>_task-<task>_tracksys-<sys>_motion.tsv``."""
    name = f"sub-{subject}_task-{task}_tracksys-{tracking_system}_motion.tsv"
    return Path(root) / f"sub-{subject}" / "motion" / name


def _read_channels(path: Path) -> pd.DataFrame:
    if not path.exists():
        raise ArmtrackError(path, "missing sidecar: channels file not found")
    try:
        channels = pd.read_csv(path, sep="\t", dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise ArmtrackError(path, f"cannot parse channels table ({exc})") from None
    missing = [c for c in _REQUIRED_CHANNEL_COLUMNS if c not in channels.columns]
    if missing:
        raise ArmtrackError(path, f"channels table lacks column(s) {', '.join(missing)}")
    duplicated = channels["name"][channels["name"].duplicated()].tolist()
    if duplicated:
        raise ArmtrackError(path, f"duplicate channel name {duplicated[0]!r}")
    key = channels[["tracked_point", "type", "component"]].apply(tuple, axis=1)
    if key.duplicated().any():
        point, kind, comp = key[key.duplicated()].iloc[0]
        raise ArmtrackError(path, f"duplicate channel {kind} {comp} for tracked point {point!r}")
    return channels


def _first_and_last_lines(path: Path) -> tuple[str | None, str | None]:
    """First and last non-blank lines, reading only the ends of the file."""
    with open(path, "rb") as handle:
        head = handle.read(1 << 16)
        handle.seek(0, 2)
        size = handle.tell()
        handle.seek(max(0, size - (1 << 16)))
        tail = handle.read()
    head_lines = [ln for ln in head.decode("utf-8", "replace").splitlines() if ln.strip()]
    tail_lines = [ln for ln in tail.decode("utf-8", "replace").splitlines() if ln.strip()]
    if not head_lines:
        return None, None
    return head_lines[0], tail_lines[-1]


def _check_row_lengths(path: Path, n_columns: int) -> None:
    """The first and last rows have one value per channel (a cheap test for a wrong
    channels table or a truncated file)."""
    first, last = _first_and_last_lines(path)
    if first is None:
        raise ArmtrackError(path, "no samples (empty file)")
    for label, line in (("row 1", first), ("truncated file: last row", last)):
        found = line.count("\t") + 1
        if found != n_columns:
            raise ArmtrackError(path, f"{label} has {found} values, the channels table "
                                f"lists {n_columns} channels")


def _read_values(path: Path, n_columns: int) -> np.ndarray:
    try:
        frame = pd.read_csv(path, sep="\t", header=None, names=range(n_columns),
                            na_values=list(_NA_STRINGS), keep_default_na=False, dtype=float,
                            skip_blank_lines=True, engine="c")
        return frame.to_numpy(dtype=float)
    except (ValueError, pd.errors.ParserError):
        pass  # find the offending cell below
    try:
        frame = pd.read_csv(path, sep="\t", header=None, dtype=str, keep_default_na=False,
                            names=range(n_columns), skip_blank_lines=True)
    except pd.errors.ParserError as exc:
        raise ArmtrackError(path, f"cannot parse values ({exc})") from None
    for column in range(n_columns):
        cells = frame[column].str.strip()
        numbers = pd.to_numeric(cells.where(~cells.isin(_NA_STRINGS)), errors="coerce")
        bad = numbers.isna() & ~cells.isin(_NA_STRINGS)
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            raise ArmtrackError(path, f"non-numeric value {cells.iloc[row]!r} at row {row + 1}, "
                                f"column {column + 1}")
    raise ArmtrackError(path, "cannot parse values")


@dataclass
class _MotionLayout:
    """What a recording's sidecars say: rate, metadata and where each channel's values are."""

    path: Path
    sampling_frequency: float
    metadata: dict
    n_columns: int
    #: (tracked point, internal kind, value columns, SI factor)
    channels: list[tuple[str, str, list[int], float]]
    latency: tuple[int, float] | None


def _motion_layout(motion_tsv: Path) -> _MotionLayout:
    channels_path, json_path = sidecar_paths(motion_tsv)
    if not motion_tsv.exists():
        raise ArmtrackError(motion_tsv, "file not found")
    if not json_path.exists():
        raise ArmtrackError(json_path, "missing sidecar: motion JSON not found")
    try:
        metadata = json.loads(json_path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ArmtrackError(json_path, f"invalid JSON ({exc.msg} at line {exc.lineno})") from None
    fs = metadata.get("SamplingFrequency")
    if not isinstance(fs, (int, float)) or not math.isfinite(fs) or fs <= 0:
        raise ArmtrackError(json_path, f"SamplingFrequency must be a positive number, got {fs!r}")
    channels = _read_channels(channels_path)
    if "sampling_frequency" in channels.columns:
        rates = pd.to_numeric(channels["sampling_frequency"].replace("n/a", np.nan),
                              errors="coerce")
        off = rates.notna() & ~np.isclose(rates, fs)
        if off.any():
            raise ArmtrackError(channels_path, f"channel {channels['name'][off].iloc[0]!r} has "
                                f"sampling_frequency {rates[off].iloc[0]} Hz, the recording "
                                f"{fs} Hz (mixed rates are not supported)")
    _check_row_lengths(motion_tsv, len(channels))
    layout = []
    kinds = channels["type"].copy()
    misc = kinds == "MISC"
    for internal, (_, components) in CHANNEL_KINDS.items():
        if BIDS_TYPE.get(internal) == "MISC":
            kinds[misc & channels["component"].isin(components)] = internal
    for (point_name, kind), group in channels.groupby([channels["tracked_point"], kinds],
                                                      sort=False):
        if kind not in CHANNEL_KINDS:
            continue  # e.g. LATENCY or a type armtrack does not use
        _, components = CHANNEL_KINDS[kind]
        by_component = dict(zip(group["component"], group.index, strict=True))
        absent = [c for c in components if c not in by_component]
        if absent:
            raise ArmtrackError(channels_path, f"{kind} of {point_name!r} lacks component(s) "
                                f"{', '.join(absent)}")
        units = set(group["units"].str.strip())
        if len(units) != 1:
            raise ArmtrackError(channels_path, f"{kind} of {point_name!r} mixes units {units}")
        unit = units.pop()
        try:
            factor = unit_factor(kind, unit)
        except KeyError as exc:
            raise ArmtrackError(channels_path, exc.args[0]) from None
        layout.append((point_name, kind, [int(by_component[c]) for c in components], factor))
    latency = None
    latency_rows = channels.index[channels["type"].str.upper() == "LATENCY"]
    if len(latency_rows):
        unit = channels.loc[latency_rows[0], "units"].strip()
        scale = {"s": 1.0, "ms": 1e-3, "us": 1e-6}.get(unit)
        if scale is None:
            raise ArmtrackError(channels_path, f"unknown unit {unit!r} for the LATENCY channel")
        latency = (int(latency_rows[0]), scale)
    return _MotionLayout(motion_tsv, float(fs), metadata, len(channels), layout, latency)


def _recording_from(values: np.ndarray, layout: _MotionLayout) -> Recording:
    points: dict[str, TrackedPoint] = {}
    for point_name, kind, columns, factor in layout.channels:
        point = points.setdefault(point_name, TrackedPoint(point_name))
        setattr(point, CHANNEL_KINDS[kind][0], values[:, columns] * factor)
    timestamps = None
    if layout.latency is not None:
        timestamps = values[:, layout.latency[0]] * layout.latency[1]
    entities = parse_entities(layout.path)
    metadata = layout.metadata
    return Recording(
        timestamps=timestamps,
        sampling_frequency=layout.sampling_frequency,
        points=points,
        task=str(metadata.get("TaskName", entities.get("task", "unknown"))),
        tracking_system=str(metadata.get("TrackingSystemName", entities.get("tracksys", "imu"))),
        subject=entities.get("sub"),
        metadata={k: v for k, v in metadata.items()
                  if k not in ("SamplingFrequency", "TaskName", "TrackingSystemName")},
        path=layout.path,
    )


def read_motion(motion_tsv: str | Path) -> Recording:
    """Read a BIDS-Motion recording into internal SI units.

    Parameters
    ----------
    motion_tsv : str or Path
        Path of a ``*_motion.tsv``; its ``_channels.tsv`` and ``_motion.json`` must sit beside it.

    Returns
    -------
    Recording
        Signals per tracked point: ACCEL m/s^2, GYRO rad/s, MAGN uT, POS m, ORNT (w, x, y, z).

    Raises
    ------
    ArmtrackError
        Missing sidecar, unknown unit, duplicate or missing channel, non-numeric cell,
        truncated file, incomplete x/y/z triple; the message names the file.
    """
    layout = _motion_layout(Path(motion_tsv))
    return _recording_from(_read_values(layout.path, layout.n_columns), layout)


def motion_duration(motion_tsv: str | Path, *, exact: bool = False) -> float:
    """s covered by a recording's rows (rows / SamplingFrequency), without parsing them:
    the rows counted (``exact``), else estimated from the file's size and its first rows'
    length (to a few per cent, in no time)."""
    layout = _motion_layout(Path(motion_tsv))
    if exact:
        return count_rows(layout.path) / layout.sampling_frequency
    with open(layout.path, "rb") as handle:
        head = handle.read(1 << 16)
    lines = max(1, head.count(b"\n"))
    size = layout.path.stat().st_size
    rows = lines if size <= len(head) else size / (len(head) / lines)
    return rows / layout.sampling_frequency


#: bytes :func:`count_rows` reads at a time
_COUNT_BLOCK = 1 << 24
#: a line end followed by an empty line (Unix or Windows line ends)
_BEFORE_BLANK_LINE = re.compile(rb"\n(?=\r?\n)")


def count_rows(motion_tsv: str | Path) -> int:
    """Rows (samples) of a ``_motion.tsv``, counted without parsing it: its non-blank lines,
    with Unix or Windows line ends, as pandas parses them (blank lines skipped)."""
    path = Path(motion_tsv)
    if not path.exists():
        raise ArmtrackError(path, "file not found")
    # lines ends, less those that close a blank line; before the file, a virtual line end
    # (a blank first line is one)
    rows, tail = 0, b"\n"
    with open(path, "rb") as handle:
        while block := handle.read(_COUNT_BLOCK):
            rows += block.count(b"\n")
            if b"\n\n" in block or b"\n\r\n" in block:  # blank lines are rare: no regex
                rows -= len(_BEFORE_BLANK_LINE.findall(block))
            # a blank line across the blocks' boundary
            start = block[:2]
            if (tail.endswith(b"\n") and (start[:1] == b"\n" or start == b"\r\n")) or \
                    (tail.endswith(b"\n\r") and start[:1] == b"\n"):
                rows -= 1
            tail = block[-2:] if len(block) >= 2 else (tail + block)[-2:]
    return rows + (not tail.endswith(b"\n"))


def _only_points(layout: _MotionLayout, points: Collection[str]) -> tuple[_MotionLayout, list]:
    """The layout of ``points``' channels alone, its columns renumbered in the order of the
    file's columns it reads (returned too)."""
    kept = [channel for channel in layout.channels if channel[0] in points]
    used = sorted({i for channel in kept for i in channel[2]}
                  | ({layout.latency[0]} if layout.latency else set()))
    where = {column: k for k, column in enumerate(used)}
    channels = [(point, kind, [where[i] for i in columns], factor)
                for point, kind, columns, factor in kept]
    latency = (where[layout.latency[0]], layout.latency[1]) if layout.latency else None
    return replace(layout, channels=channels, latency=latency), used


def iter_motion(motion_tsv: str | Path, rows: int, points: Collection[str] | None = None):
    """Read a recording ``rows`` samples at a time (bounded memory for long recordings).

    ``points``: parse only these tracked points' columns (the others are left out of the
    recordings yielded).

    Yields
    ------
    Recording
        The next ``rows`` samples (fewer at the end), as :func:`read_motion` reads them
        (same metadata and path).

    Raises
    ------
    ArmtrackError
        As :func:`read_motion`; a non-numeric cell or a row of the wrong length is named by
        its row range.
    """
    layout = _motion_layout(Path(motion_tsv))
    path = layout.path
    used = None
    if points is not None:
        layout, used = _only_points(layout, set(points))
    reader = pd.read_csv(path, sep="\t", header=None, names=range(layout.n_columns),
                         usecols=used, na_values=list(_NA_STRINGS), keep_default_na=False,
                         dtype=float, skip_blank_lines=True, engine="c", chunksize=rows)
    first = 0
    while True:
        try:
            frame = next(reader)
        except StopIteration:
            return
        except (ValueError, pd.errors.ParserError) as exc:
            raise ArmtrackError(path, f"cannot parse values after row {first} "
                                f"({str(exc).splitlines()[0]})") from None
        values = frame.to_numpy(dtype=float)
        yield _recording_from(values, layout)
        first += len(values)


def write_motion(motion_tsv: str | Path, recording: Recording, *, overwrite: bool = False,
                 units: dict[str, str] | None = None) -> Path:
    """Write a recording as BIDS-Motion (``_motion.tsv``, ``_channels.tsv``, ``_motion.json``).

    Parameters
    ----------
    motion_tsv : str or Path
        Target ``*_motion.tsv``; parent folders are created.
    recording : Recording
        Signals in internal SI units.
    overwrite : bool
        Refuse (ArmtrackError) to replace existing files unless True.
    units : dict of str to str, optional
        Unit to write per channel type (e.g. ``{"GYRO": "deg/s"}``); internal units otherwise.

    Returns
    -------
    Path
        The ``_motion.tsv`` written.
    """
    motion_tsv = Path(motion_tsv)
    check_targets(motion_tsv, overwrite)
    channels, columns = motion_channels(recording, units)
    motion_tsv.parent.mkdir(parents=True, exist_ok=True)
    table = np.column_stack(columns)
    motion_tsv.write_bytes(format_table(table, column_decimals(table, _SIGNIFICANT_DIGITS)))
    _write_sidecars(motion_tsv, recording, channels, recording.duration)
    return motion_tsv


def motion_channels(recording: Recording, units: dict[str, str] | None = None
                    ) -> tuple[pd.DataFrame, list[np.ndarray]]:
    """The ``_channels.tsv`` table of a recording and its columns (each (N,), in the written
    ``units`` per channel type, internal units otherwise), in the order written."""
    units = {**INTERNAL_UNITS, **(units or {})}
    rows, columns = [], []
    n = recording.n_samples
    for point in recording.points.values():
        for kind in point.kinds():
            attr, components = CHANNEL_KINDS[kind]
            data = np.asarray(getattr(point, attr), dtype=float)
            if data.shape != (n, len(components)):
                raise ValueError(f"{point.name} {kind}: shape {data.shape}, expected "
                                 f"({n}, {len(components)})")
            factor = unit_factor(kind, units[kind])
            for i, component in enumerate(components):
                name = (f"{point.name}_{component}" if kind in BIDS_TYPE
                        else f"{point.name}_{kind.lower()}_{component}")
                rows.append({"name": name,
                             "component": component, "type": BIDS_TYPE.get(kind, kind),
                             "tracked_point": point.name, "units": units[kind],
                             "sampling_frequency": recording.sampling_frequency})
                columns.append(data[:, i] / factor)
    if not columns:
        raise ValueError("recording has no channels to write")
    return pd.DataFrame(rows), columns


def motion_decimals(peaks: np.ndarray) -> np.ndarray:
    """Decimals written per column of a ``_motion.tsv`` whose columns' largest magnitudes
    are ``peaks`` (C,) (as :func:`write_motion` chooses them from the whole table)."""
    return column_decimals(np.asarray(peaks, dtype=float)[None, :], _SIGNIFICANT_DIGITS)


def write_motion_blocks(motion_tsv: str | Path, blocks: Iterable[Recording],
                        decimals: Sequence[int], *, overwrite: bool = False,
                        units: dict[str, str] | None = None) -> Path:
    """Write a recording as BIDS-Motion a block of rows at a time, in bounded memory: the
    files :func:`write_motion` writes of the blocks laid end to end, given the decimals it
    would choose (:func:`motion_decimals` of the columns' largest magnitudes, measured in a
    first pass).

    Parameters
    ----------
    motion_tsv : str or Path
        Target ``*_motion.tsv``; parent folders are created.
    blocks : iterable of Recording
        Consecutive rows, each block with the same points and channels; the first gives the
        task, rate and metadata.
    decimals : sequence of int
        Per column, in the order :func:`motion_channels` gives them.
    overwrite, units
        As :func:`write_motion`.

    Returns
    -------
    Path
        The ``_motion.tsv`` written.  The rows go to a ``.partial`` file renamed at the end,
        so that an interrupted import leaves no recording that looks complete.
    """
    motion_tsv = Path(motion_tsv)
    check_targets(motion_tsv, overwrite)
    partial = motion_tsv.with_name(motion_tsv.name + ".partial")
    motion_tsv.parent.mkdir(parents=True, exist_ok=True)
    first, channels, rows = None, None, 0
    try:
        with open(partial, "wb") as handle:
            for block in blocks:
                names, columns = motion_channels(block, units)
                if first is None:
                    first, channels = block, names
                elif not names.equals(channels):
                    raise ValueError("blocks with different channels")
                for text in iter_table(np.column_stack(columns), decimals):
                    handle.write(text)
                rows += block.n_samples
        if first is None:
            raise ValueError("no rows to write")
        partial.replace(motion_tsv)
    finally:
        partial.unlink(missing_ok=True)
    _write_sidecars(motion_tsv, first, channels, rows / first.sampling_frequency)
    return motion_tsv


def check_targets(motion_tsv: Path, overwrite: bool = False) -> None:
    """Refuse (ArmtrackError) to replace a recording's files unless ``overwrite``."""
    for target in (motion_tsv, *sidecar_paths(motion_tsv)):
        if target.exists() and not overwrite:
            raise ArmtrackError(target, "exists already; not overwritten")


def _write_sidecars(motion_tsv: Path, recording: Recording, channels: pd.DataFrame,
                    duration: float) -> None:
    """The ``_channels.tsv`` and ``_motion.json`` of a recording ``duration`` s long."""
    channels_path, json_path = sidecar_paths(motion_tsv)
    channels.to_csv(channels_path, sep="\t", index=False)
    metadata = {
        "TaskName": recording.task,
        "TrackingSystemName": recording.tracking_system,
        "SamplingFrequency": recording.sampling_frequency,
        "RecordingDuration": duration,
        "MissingValues": "n/a",
        **recording.metadata,
    }
    json_path.write_text(json.dumps(metadata, indent=2) + "\n", encoding="utf-8")


def read_participants(root: str | Path) -> pd.DataFrame:
    """``participants.tsv`` of a dataset, indexed by subject label (without ``sub-``).

    Returns
    -------
    DataFrame
        At least ``upper_arm_length`` and ``forearm_length`` (m) when present in the file.
    """
    path = Path(root) / "participants.tsv"
    if not path.exists():
        raise ArmtrackError(path, "participants file not found (a TSV with columns "
                            "participant_id, upper_arm_length and forearm_length in m, and arm "
                            "right or left: one row per subject, e.g. sub-01)")
    table = pd.read_csv(path, sep="\t", na_values=["n/a"])
    if "participant_id" not in table.columns:
        raise ArmtrackError(path, "participants table lacks column participant_id")
    table.index = table.pop("participant_id").str.removeprefix("sub-")
    return table


def chosen_subjects(root: str | Path, subjects=None) -> list[str]:
    """The subject labels (without ``sub-``) a batch over the dataset at ``root`` runs on:
    ``subjects`` where given, every row of ``participants.tsv`` otherwise; an
    :class:`ArmtrackError` names the labels ``participants.tsv`` lacks."""
    participants = read_participants(root)
    chosen = list(participants.index) if not subjects else list(subjects)
    unknown = [s for s in chosen if s not in participants.index]
    if unknown:
        raise ArmtrackError(Path(root) / "participants.tsv",
                            f"no subject(s) {', '.join(unknown)}")
    return chosen


#: ``participants.json``'s description of the columns armtrack reads
PARTICIPANT_COLUMNS = {
    "upper_arm_length": {"Description": "shoulder (humeral head centre) to elbow",
                         "Units": "m"},
    "forearm_length": {"Description": "elbow to wrist centre", "Units": "m"},
}


def write_participants(root: str | Path, table: pd.DataFrame) -> Path:
    """Write ``participants.tsv`` (index = subject label) and its JSON description (a
    study's own descriptions of other columns kept)."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    out = table.copy()
    out.insert(0, "participant_id", ["sub-" + s for s in out.index])
    path = root / "participants.tsv"
    out.to_csv(path, sep="\t", index=False, na_rep="n/a")
    described = root / "participants.json"
    description = json.loads(described.read_text()) if described.exists() else {}
    described.write_text(json.dumps({**description, **PARTICIPANT_COLUMNS}, indent=2) + "\n")
    return path


def check_segment_lengths(source, upper_arm_length: float, forearm_length: float) -> None:
    """Refuse (ArmtrackError naming ``source``) segment lengths that are not metres (None:
    not given, not checked)."""
    for label, value in (("upper arm", upper_arm_length), ("forearm", forearm_length)):
        if value is not None and not (np.isfinite(value) and 0.05 < value < 1.0):
            raise ArmtrackError(source, f"{label} length {value} m is implausible "
                                "(expected metres, 0.05 to 1)")


def participant_update(root: str | Path, subject: str, *,
                       upper_arm_length: float | None = None,
                       forearm_length: float | None = None) -> pd.DataFrame | None:
    """``participants.tsv`` with sub-``subject``'s tape-measured lengths (m) added, not yet
    written (None where none is given): a value already there is kept, and a different one
    refused (ArmtrackError naming the file: a study's table is changed by hand)."""
    values = {key: value for key, value in (("upper_arm_length", upper_arm_length),
                                            ("forearm_length", forearm_length))
              if value is not None}
    if not values:
        return None
    path = Path(root) / "participants.tsv"
    check_segment_lengths(path, upper_arm_length, forearm_length)
    table = read_participants(root) if path.exists() else pd.DataFrame()
    for key, value in values.items():
        if subject in table.index and key in table.columns and pd.notna(table.loc[subject, key]):
            held = float(table.loc[subject, key])
            if not np.isclose(held, value, rtol=0, atol=5e-4):
                raise ArmtrackError(path, f"sub-{subject}'s {key} is {held:g} m already; not "
                                    f"changed to {value:g} m (edit the table to change it)")
    for key, value in values.items():
        table.loc[subject, key] = float(value)
    return table


def record_participant(root: str | Path, subject: str, *,
                       upper_arm_length: float | None = None,
                       forearm_length: float | None = None) -> Path | None:
    """Add sub-``subject``'s lengths to ``participants.tsv`` (:func:`participant_update`)
    and write it; None where none is given."""
    table = participant_update(root, subject, upper_arm_length=upper_arm_length,
                               forearm_length=forearm_length)
    return None if table is None else write_participants(root, table)


def generated_by_entry(name: str = "armtrack") -> dict:
    """A BIDS ``GeneratedBy`` entry: ``name`` and the armtrack version that wrote the file."""
    from armtrack import __version__

    return {"Name": name, "Version": __version__}


def ensure_dataset_description(root: str | Path, generated_by: str) -> Path:
    """The dataset's ``dataset_description.json``, written (named after the folder) where a
    recording is the first of a new dataset: BIDS requires one, and an existing one is the
    study's own, kept as it is."""
    path = Path(root) / "dataset_description.json"
    if path.exists():
        return path
    return write_dataset_description(root, Path(root).resolve().name, generated_by)


def write_dataset_description(root: str | Path, name: str, generated_by: str,
                              dataset_type: str = "raw") -> Path:
    """Write ``dataset_description.json`` (BIDS 1.9; ``dataset_type`` ``raw`` or
    ``derivative``)."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    path = root / "dataset_description.json"
    description = {
        "Name": name,
        "BIDSVersion": "1.9.0",
        "DatasetType": dataset_type,
        "GeneratedBy": [generated_by_entry(generated_by)],
    }
    path.write_text(json.dumps(description, indent=2) + "\n")
    return path


def find_recordings(root: str | Path, *, subject: str | None = None, task: str | None = None,
                    tracking_system: str | None = None) -> list[Path]:
    """``_motion.tsv`` files of a dataset matching the given entities, sorted."""
    found = []
    for path in sorted(Path(root).glob("sub-*/motion/*_motion.tsv")):
        ent = parse_entities(path)
        if subject is not None and ent.get("sub") != subject:
            continue
        if task is not None and ent.get("task") != task:
            continue
        if tracking_system is not None and ent.get("tracksys") != tracking_system:
            continue
        found.append(path)
    return found
