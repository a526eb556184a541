"""Optical marker data: one table type and readers for C3D, CODA-style TSV, TRC, BIDS-Motion.

Every reader returns a :class:`MarkerTable`: positions in metres, NaN where a marker is
occluded (or its C3D residual is negative), the system's own frame and clock.
"""

from __future__ import annotations

import warnings
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from armtrack.core.errors import ArmtrackError

_LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}


@dataclass
class MarkerTable:
    """Marker trajectories of one optical recording.

    Attributes
    ----------
    sampling_frequency : float
        Hz; frame ``k`` is at ``k / sampling_frequency`` s of the optical clock.
    positions : dict of str to ndarray (N, 3)
        Marker label to position, m, in the optical system's frame; NaN when occluded.
    source : str
        File it came from.
    """

    sampling_frequency: float
    positions: dict[str, np.ndarray]
    source: str = ""
    metadata: dict = field(default_factory=dict)

    @property
    def labels(self) -> list[str]:
        """Marker labels in file order."""
        return list(self.positions)

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return len(next(iter(self.positions.values()))) if self.positions else 0

    @property
    def time(self) -> np.ndarray:
        """Frame times, s, (N,)."""
        return np.arange(self.n_frames) / self.sampling_frequency

    def marker(self, label: str) -> np.ndarray:
        """Positions (N, 3) of ``label``; ArmtrackError naming the file when it is absent."""
        if label not in self.positions:
            raise ArmtrackError(self.source or "markers",
                                missing_marker_message(label, self.source, self.labels))
        return self.positions[label]


def mirror_markers(table: MarkerTable, axis: int) -> MarkerTable:
    """The mirror image of a marker recording: lab axis ``axis`` (0, 1 or 2) negated.

    With a horizontal ``axis`` the mirror plane is vertical, and a right arm's markers become
    those of a left arm moving as its mirror image (a person's sides are mirror images);
    labels are kept, so a right arm's labels then name the left arm's landmarks.
    """
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0, 1 or 2, got {axis!r}")
    flip = np.ones(3)
    flip[axis] = -1.0
    return MarkerTable(table.sampling_frequency,
                       {k: np.asarray(v, dtype=float) * flip for k, v in table.positions.items()},
                       source=table.source, metadata=dict(table.metadata))


def _unit_factor(unit: str, source) -> float:
    key = unit.strip().lower()
    if key not in _LENGTH_UNITS:
        raise ArmtrackError(source, f"unknown length unit {unit!r} (known: m, cm, mm)")
    return _LENGTH_UNITS[key]


def _keeps(labels: Collection[str] | None, label: str) -> bool:
    return labels is None or label in labels


def read_c3d(path: str | Path, labels: Collection[str] | None = None) -> MarkerTable:
    """Markers of a C3D file: POINT RATE, LABELS, UNITS; a negative residual word = NaN.

    The blocks of :func:`iter_c3d` joined: only ``labels`` kept (all without), and the frame
    count of files beyond 65535 frames read from their parameters (TRIAL:ACTUAL_END_FIELD,
    POINT:LONG_FRAMES), not from the end of the file (whose padding is not a frame).
    """
    return _joined(iter_c3d(path, READ_ROWS, labels), path, c3d_frame_count(path)[0])


def c3d_frame_count(path: str | Path) -> tuple[int, float]:
    """Frames and point rate (Hz) of a C3D file, from its header and parameters only."""
    with _C3DReader(Path(path)) as (reader, _):
        return int(reader.frame_count), float(reader.point_rate)


def _c3d_labels(reader) -> list[str]:
    """The labels of a C3D's markers (its POINT:USED first labels), from the ``c3d``
    package's reader."""
    return [str(label).strip() for label in reader.point_labels][:int(reader.point_used)]


class _C3DReader:
    """``with _C3DReader(path) as (reader, handle)``: the ``c3d`` package's reader of the
    header and parameters (not the data), with a one-line error naming a file it cannot
    read."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self):
        import c3d

        if not self.path.exists():
            raise ArmtrackError(self.path, "file not found")
        self.handle = open(self.path, "rb")
        try:
            with warnings.catch_warnings():  # "no analog data found": a markers-only file
                warnings.simplefilter("ignore")
                reader = c3d.Reader(self.handle)
        except Exception as exc:  # the package raises ValueError/AssertionError/struct.error
            self.handle.close()
            raise ArmtrackError(self.path, f"cannot read C3D ({exc})") from None
        return reader, self.handle

    def __exit__(self, *exc_info):
        self.handle.close()


def iter_c3d(path: str | Path, rows: int = 65_536,
             labels: Collection[str] | None = None) -> Iterator[MarkerTable]:
    """The markers of a C3D file, ``rows`` frames at a time, as :func:`read_c3d` reads them
    (m, NaN where the residual word is negative), only ``labels`` kept (all without).

    The header and parameters come from the ``c3d`` package (processor type, scale, frame
    count of files beyond 65535 frames); the data section is read a block of frames at a
    time with numpy, so that memory follows the block, not the file (ezc3d holds every
    frame and channel of a file as float64, and counts the frames of a long file from its
    size, its last block's padding with them).

    Yields
    ------
    MarkerTable
        Consecutive blocks of frames (the last one shorter), positions (rows, 3), m.
    """
    from c3d.c3d import DEC_to_IEEE_BYTES

    path = Path(path)
    with _C3DReader(path) as (reader, handle):
        names = _c3d_labels(reader)
        rate = float(reader.point_rate)
        units = reader.get("POINT:UNITS")
        unit = (units.string_value.strip() if units is not None else "") or "mm"
        factor = _unit_factor(unit, path)
        points, frames = int(reader.point_used), int(reader.frame_count)
        is_float = reader.point_scale < 0
        word = 4 if is_float else 2
        point_bytes = 4 * points * word
        frame_bytes = point_bytes + int(reader.analog_used) * int(reader.analog_per_frame) * word
        order = ">" if reader.proc_type == "MIPS" else "<"
        kept = [i for i, label in enumerate(names) if _keeps(labels, label)]
        handle.seek((reader.header.data_block - 1) * 512)
        done = 0
        while done < frames:
            count = min(rows, frames - done)
            raw = handle.read(count * frame_bytes)
            if len(raw) < count * frame_bytes:
                raise ArmtrackError(path, f"truncated C3D: {done + len(raw) // frame_bytes} "
                                    f"of {frames} frames")
            block = np.frombuffer(raw, dtype=np.uint8).reshape(count, frame_bytes)
            words = np.ascontiguousarray(block[:, :point_bytes])
            if not is_float:
                values = words.view(f"{order}i2").reshape(count, points, 4).astype(float)
                values[..., :3] *= reader.point_scale
            elif reader.proc_type == "DEC":
                values = DEC_to_IEEE_BYTES(words.tobytes()).reshape(count, points, 4)
            else:
                values = words.view(f"{order}f4").reshape(count, points, 4)
            xyz = values[:, kept, :3].astype(float) * factor
            # the residual word: negative for a marker the system did not see
            xyz[values[:, kept, 3] < 0] = np.nan
            yield MarkerTable(rate, {names[i]: xyz[:, k] for k, i in enumerate(kept)},
                              str(path), {"units": unit})
            done += count


def write_c3d(path: str | Path, table: MarkerTable, unit: str = "mm") -> Path:
    """Write markers to a C3D file (Intel floats; NaN frames marked unseen: residual -1),
    with the frame count in TRIAL:ACTUAL_END_FIELD beyond 65535 frames (the ``c3d``
    package's writer; ezc3d 1.7 writes 65535 there)."""
    import c3d

    factor = _unit_factor(unit, path)
    writer = c3d.Writer(point_rate=float(table.sampling_frequency), point_scale=-1.0,
                        point_units=unit)
    writer.set_point_labels(table.labels)
    values = np.zeros((table.n_frames, len(table.labels), 5), dtype=np.float32)
    for k, label in enumerate(table.labels):
        values[:, k, :3] = table.positions[label] / factor
    unseen = np.isnan(values[..., :3]).any(axis=2)
    values[unseen] = 0.0
    values[unseen, 3] = -1.0
    none = np.zeros((0, 0), dtype=np.float32)
    writer.add_frames([(frame, none) for frame in values])
    with open(path, "wb") as handle, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no analog data found": a markers-only file
        writer.write(handle)
    return Path(path)


def _joined(blocks: Iterator[MarkerTable], path, expected: int = 0,
            bar=None) -> MarkerTable:
    """The consecutive blocks of one file as one table, each marker's array made at the
    ``expected`` frames (a count or an estimate; grown by doubling beyond it) and filled
    block by block: the blocks are not held beside their concatenation, and the heap is not
    left fragmented by them (an hour of BIDS-Motion markers at 200 Hz: 290 MB resident for
    140 MB of positions when the parts were joined).  ``bar``: a tqdm bar to advance by each
    block's frames.  ArmtrackError when there is no frame."""
    positions: dict[str, np.ndarray] = {}
    first, filled = None, 0
    for table in blocks:
        if first is None:
            first = table
        rows = table.n_frames
        for label, values in table.positions.items():
            target = positions.get(label)
            if target is None:
                target = positions[label] = np.empty((max(expected, rows), 3))
            elif filled + rows > len(target):  # more frames than expected: grow
                grown = np.empty((max(2 * len(target), filled + rows), 3))
                grown[:filled] = target[:filled]
                target = positions[label] = grown
            target[filled:filled + rows] = values
        filled += rows
        if bar is not None:
            bar.update(rows)
    if first is None:
        raise ArmtrackError(path, "no samples (empty file)")
    return MarkerTable(first.sampling_frequency,
                       {label: values[:filled] for label, values in positions.items()},
                       first.source or str(path), dict(first.metadata))


def read_coda_tsv(path: str | Path, unit: str | None = None,
                  labels: Collection[str] | None = None) -> MarkerTable:
    """A CODA-style export: a time column (s) then ``<marker>_x/_y/_z`` columns.

    Tab- or comma-separated with one header row; the unit comes from ``unit``, else from a
    ``(mm)``-style suffix in the header, else mm (CODA's default).  The rate is taken from
    the time column (the median step).  ``labels``: read only these markers' columns.  The
    blocks of :func:`iter_coda_tsv` joined, into arrays made at the estimated frames
    (:func:`marker_frame_count`).
    """
    return _joined(iter_coda_tsv(path, READ_ROWS, unit, labels), path,
                   marker_frame_count(path) or 0)


@dataclass
class _CodaLayout:
    sep: str
    columns: list  # the kept columns' names, the unit suffix taken off
    wanted: list  # their positions in the file
    time_column: str
    unit: str | None  # of the header, if it names one


def _coda_layout(path: Path, labels) -> _CodaLayout:
    if not path.exists():
        raise ArmtrackError(path, "file not found")
    sep = "," if path.suffix.lower() == ".csv" else "\t"
    try:
        header = pd.read_csv(path, sep=sep, nrows=0)
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise ArmtrackError(path, f"cannot parse ({exc})") from None
    columns = [str(c).strip() for c in header.columns]
    header_unit = None
    for i, c in enumerate(columns):
        if c.endswith(")") and "(" in c:
            header_unit = c[c.rindex("(") + 1:-1]
            columns[i] = c[:c.rindex("(")].strip()
    time_column = next((c for c in columns if c.lower() in ("time", "time_s", "t")), None)
    if time_column is None:
        raise ArmtrackError(path, "no time column (time, time_s or t)")
    # only the time and the kept markers' columns are parsed (a long export, many markers)
    wanted = [i for i, c in enumerate(columns) if c == time_column or labels is None
              or (c[-2:] in ("_x", "_y", "_z") and c[:-2] in labels)]
    return _CodaLayout(sep, [columns[i] for i in wanted], wanted, time_column, header_unit)


def _coda_chunks(path: Path, layout: _CodaLayout, rows: int, columns: list[int]):
    """The file's data rows, ``rows`` at a time, only ``columns`` (file positions) parsed."""
    try:
        yield from pd.read_csv(path, sep=layout.sep, na_values=["", "n/a", "NaN", "-"],
                               usecols=columns, chunksize=rows)
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise ArmtrackError(path, f"cannot parse ({exc})") from None


def _median_step(path: Path, layout: _CodaLayout, rows: int) -> float:
    """The median step of the time column read a block at a time
    (:class:`armtrack.core.steps.StepCounts`: exactly ``np.median`` of all steps);
    ArmtrackError unless the time increases strictly."""
    from armtrack.core.steps import StepCounts

    steps = StepCounts()
    time_position = layout.wanted[layout.columns.index(layout.time_column)]
    for chunk in _coda_chunks(path, layout, rows, [time_position]):
        if not np.all(steps.add(chunk.iloc[:, 0].to_numpy(dtype=float)) > 0):
            raise ArmtrackError(path, "time column is not strictly increasing")
    if steps.total == 0:
        raise ArmtrackError(path, "time column is not strictly increasing")
    return steps.median()


def iter_coda_tsv(path: str | Path, rows: int = 65_536, unit: str | None = None,
                  labels: Collection[str] | None = None) -> Iterator[MarkerTable]:
    """A CODA-style export (:func:`read_coda_tsv`) ``rows`` frames at a time: the time column
    read first for the rate, then the kept markers' columns a block of rows at a time.

    Yields
    ------
    MarkerTable
        Consecutive blocks of frames, positions (rows, 3), m.
    """
    path = Path(path)
    layout = _coda_layout(path, labels)
    rate = float(1.0 / _median_step(path, layout, rows))
    name = unit or (layout.unit if layout.unit not in (None, "s") else "mm")
    factor = _unit_factor(name, path)
    markers = [c[:-2] for c in layout.columns if c.endswith("_x")]
    for label in markers:
        if not all(f"{label}_{a}" in layout.columns for a in "yz"):
            raise ArmtrackError(path, f"marker {label!r} lacks a _y or _z column")
    if not markers:
        raise ArmtrackError(path, "no <marker>_x/_y/_z columns")
    for frame in _coda_chunks(path, layout, rows, layout.wanted):
        frame.columns = layout.columns
        positions = {}
        for label in markers:
            try:
                positions[label] = frame[[f"{label}_{a}" for a in "xyz"]].to_numpy(
                    dtype=float) * factor
            except ValueError:
                raise ArmtrackError(path, f"non-numeric values for marker {label!r}") from None
        yield MarkerTable(rate, positions, str(path), {"units": unit or layout.unit or "mm"})


def read_trc(path: str | Path, labels: Collection[str] | None = None) -> MarkerTable:
    """An OpenSim TRC file (tab separated; header with DataRate and Units; 2 label rows).

    ``labels``: read only these markers' columns.  The blocks of :func:`iter_trc` joined,
    into arrays made at the header's NumFrames (:func:`marker_frame_count`).
    """
    return _joined(iter_trc(path, READ_ROWS, labels), path, marker_frame_count(path) or 0)


def iter_trc(path: str | Path, rows: int = 65_536,
             labels: Collection[str] | None = None) -> Iterator[MarkerTable]:
    """An OpenSim TRC file (:func:`read_trc`) ``rows`` data lines at a time, only the kept
    markers' columns parsed; a non-numeric cell is an ArmtrackError naming its data row.

    Yields
    ------
    MarkerTable
        Consecutive blocks of frames, positions (rows, 3), m.
    """
    path = Path(path)
    if not path.exists():
        raise ArmtrackError(path, "file not found")
    with open(path, encoding="utf-8", errors="replace") as handle:
        lines = [line.rstrip("\r\n") for line, _ in zip(handle, range(6), strict=False)]
    if len(lines) < 6:
        raise ArmtrackError(path, "truncated TRC file (needs 5 header lines and data)")
    header = _trc_header_of(lines)
    try:
        rate = float(header.get("DataRate") or header["CameraRate"])
    except (KeyError, ValueError):
        raise ArmtrackError(path, "TRC header lacks DataRate") from None
    factor = _unit_factor(header.get("Units", "mm"), path)
    found = _trc_labels(lines)
    width = 2 + 3 * len(found)
    kept = [k for k, label in enumerate(found) if _keeps(labels, label)]
    columns = [0, 1] + [2 + 3 * k + a for k in kept for a in range(3)]
    # the data rows straight from the file, only the kept markers' columns parsed
    chunks = pd.read_csv(path, sep="\t", header=None, skiprows=5, usecols=columns,
                         names=range(width), skipinitialspace=True, dtype=str,
                         skip_blank_lines=True, encoding="utf-8", encoding_errors="replace",
                         chunksize=rows)
    done = 0
    for table in chunks:
        table = table[table.notna().any(axis=1)]  # whitespace-only lines
        numbers = table.apply(pd.to_numeric, errors="coerce")
        bad = numbers.isna() & table.notna() & (table.apply(lambda c: c.str.strip()) != "")
        if bad.to_numpy().any():
            i, j = np.argwhere(bad.to_numpy())[0]
            raise ArmtrackError(path, f"non-numeric value {table.iat[i, j].strip()!r} at data "
                                f"row {done + i + 1}")
        data = numbers.to_numpy(dtype=float)
        done += len(data)
        yield MarkerTable(rate, {found[k]: data[:, 2 + 3 * n:5 + 3 * n] * factor
                                 for n, k in enumerate(kept)},
                          str(path), {"units": header.get("Units", "mm")})


def write_trc(path: str | Path, table: MarkerTable, unit: str = "mm") -> Path:
    """Write an OpenSim TRC file (empty cells where occluded)."""
    factor = _unit_factor(unit, path)
    n = table.n_frames
    head = [f"PathFileType\t4\t(X/Y/Z)\t{Path(path).name}",
            "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
            "OrigDataStartFrame\tOrigNumFrames",
            f"{table.sampling_frequency:g}\t{table.sampling_frequency:g}\t{n}\t"
            f"{len(table.labels)}\t{unit}\t{table.sampling_frequency:g}\t1\t{n}",
            "Frame#\tTime\t" + "\t\t\t".join(table.labels),
            "\t\t" + "\t".join(f"X{k + 1}\tY{k + 1}\tZ{k + 1}" for k in range(len(table.labels)))]
    body = []
    for i in range(n):
        cells = [str(i + 1), f"{i / table.sampling_frequency:.6f}"]
        for label in table.labels:
            p = table.positions[label][i] / factor
            cells += ["" if np.isnan(v) else f"{v:.4f}" for v in p]
        body.append("\t".join(cells))
    Path(path).write_text("\n".join(head + body) + "\n")
    return Path(path)


def from_recording(recording) -> MarkerTable:
    """A BIDS-Motion optical recording (POS channels per tracked point) as a MarkerTable."""
    positions = {name: point.pos for name, point in recording.points.items()
                 if point.pos is not None}
    if not positions:
        raise ArmtrackError(recording.path or "recording", "no POS channels (not an optical "
                            "recording)")
    return MarkerTable(recording.sampling_frequency, positions, str(recording.path or ""))


#: frames of a BIDS-Motion optical recording read at a time
READ_ROWS = 100_000


def read_motion_markers(path: str | Path, labels: Collection[str] | None = None, *,
                        progress: bool | None = False) -> MarkerTable:
    """The markers of a BIDS-Motion optical recording (``*_motion.tsv``), read
    :data:`READ_ROWS` frames at a time and only ``labels`` kept (all without), so that
    memory follows the markers kept, not the file.

    The rows are counted first (:func:`armtrack.io.bids.count_rows`, no parsing) and each
    marker's array made once at its full length (:func:`_joined`).  ``progress``: a
    progress bar (tqdm) over the frames of a file longer than :data:`READ_ROWS` frames;
    None: where stderr is a terminal.
    """
    import sys

    from tqdm import tqdm

    from armtrack.io.bids import count_rows, iter_motion

    expected = count_rows(path)
    show = (sys.stderr.isatty() if progress is None else progress) and expected > READ_ROWS
    with tqdm(total=expected, desc="reading markers", unit="frame", disable=not show,
              mininterval=0.5) as bar:
        # only the kept points parsed
        return _joined((from_recording(chunk) for chunk in iter_motion(path, READ_ROWS, labels)),
                       path, expected, bar)


def read_markers(path: str | Path, labels: Collection[str] | None = None, *,
                 progress: bool | None = False) -> MarkerTable:
    """Any supported optical file, by name: ``.c3d``, ``.trc``, ``*_motion.tsv``, ``.tsv/.csv``.

    ``labels``: keep only these markers (a validation needs a handful of a lab's set); the
    text formats then parse only their columns, and a C3D keeps only their values of each
    block of frames it reads.
    ``progress``: a progress bar while a long BIDS-Motion file is read (read a block of
    frames at a time; the other formats are read at once), None: where stderr is a terminal.
    """
    path = Path(path)
    name = path.name.lower()
    if name.endswith(".c3d"):
        return read_c3d(path, labels)
    if name.endswith(".trc"):
        return read_trc(path, labels)
    if name.endswith("_motion.tsv"):
        return read_motion_markers(path, labels, progress=progress)
    if name.endswith((".tsv", ".csv", ".txt")):
        return read_coda_tsv(path, labels=labels)
    raise ArmtrackError(path, "unknown optical file type (expected .c3d, .trc, _motion.tsv, "
                        ".tsv or .csv)")


def iter_markers(path: str | Path, rows: int = 65_536,
                 labels: Collection[str] | None = None) -> Iterator[MarkerTable]:
    """Any supported optical file (as :func:`read_markers`) in consecutive blocks of at most
    ``rows`` frames, only ``labels`` kept: :func:`iter_c3d`, :func:`iter_trc`,
    :func:`iter_coda_tsv`, or :func:`armtrack.io.bids.iter_motion` for BIDS-Motion."""
    path = Path(path)
    name = path.name.lower()
    if name.endswith(".c3d"):
        yield from iter_c3d(path, rows, labels)
    elif name.endswith("_motion.tsv"):
        from armtrack.io.bids import iter_motion

        for chunk in iter_motion(path, rows, labels):
            yield from_recording(chunk)
    elif name.endswith(".trc"):
        yield from iter_trc(path, rows, labels)
    elif name.endswith((".tsv", ".csv", ".txt")):
        yield from iter_coda_tsv(path, rows, labels=labels)
    else:
        yield read_markers(path, labels)  # its error: an unknown type


def _extent(path: Path) -> tuple[int, float] | None:
    """Frames (exact, or estimated for a CODA export) and rate of a C3D, TRC or CODA file,
    known without reading its data; None where the format or the file does not tell."""
    name = path.name.lower()
    if not path.exists():
        return None
    if name.endswith(".c3d"):
        return c3d_frame_count(path)
    if name.endswith(".trc"):
        return _trc_extent(path)
    if name.endswith((".tsv", ".csv", ".txt")) and not name.endswith("_motion.tsv"):
        return _coda_extent(path)
    return None


def marker_frame_count(path: str | Path) -> int | None:
    """Frames of an optical file known without reading its data: a C3D's parameters, a
    BIDS-Motion file's rows counted, a TRC's header, a CODA export's estimated from its
    first rows (to about 10 %); None where the file does not tell."""
    path = Path(path)
    if path.name.lower().endswith("_motion.tsv") and path.exists():
        from armtrack.io.bids import count_rows

        return count_rows(path)
    extent = _extent(path)
    return None if extent is None else extent[0]


def marker_duration(path: str | Path) -> float | None:
    """s of frames of an optical file known without reading its data (as
    :func:`marker_frame_count`; a BIDS-Motion file's from its size,
    :func:`armtrack.io.bids.motion_duration`), None for a file that is not there or does
    not tell."""
    path = Path(path)
    if path.name.lower().endswith("_motion.tsv") and path.exists():
        from armtrack.io.bids import motion_duration

        return motion_duration(path)
    extent = _extent(path)
    return None if extent is None or not extent[1] > 0 else extent[0] / extent[1]


#: labels a missing marker's error lists at most (a whole-body set of a lab's is 40-100)
LISTED_LABELS = 100


def marker_labels(path: str | Path) -> list[str] | None:
    """The labels of the markers an optical file holds, in file order, from its header
    alone (a C3D's parameters, a TRC's label row, a CODA export's ``_x`` columns, a
    BIDS-Motion recording's tracked points with POS channels); None where the file cannot
    be read or does not tell (what a missing marker's error lists: a validation keeps only
    the markers it uses, so its tables cannot)."""
    path = Path(path)
    name = path.name.lower()
    try:
        if name.endswith(".c3d"):
            with _C3DReader(path) as (reader, _):
                return _c3d_labels(reader)
        if name.endswith(".trc"):
            with open(path, encoding="utf-8", errors="replace") as handle:
                lines = [line.rstrip("\r\n") for line, _ in zip(handle, range(4),
                                                                  strict=False)]
            return _trc_labels(lines)
        if name.endswith("_motion.tsv"):
            from armtrack.io.bids import sidecar_paths

            channels = pd.read_csv(sidecar_paths(path)[0], sep="\t", dtype=str)
            positions = channels[channels["type"].str.upper() == "POS"]
            return list(dict.fromkeys(positions["tracked_point"]))
        if name.endswith((".tsv", ".csv", ".txt")):
            columns = _coda_layout(path, labels=None).columns
            return [c[:-2] for c in columns if c.endswith("_x")]
    except (ArmtrackError, OSError, KeyError, IndexError, ValueError,
            pd.errors.ParserError, pd.errors.EmptyDataError):
        return None
    return None


def missing_marker_message(label: str, source, kept) -> str:
    """The error of a marker ``label`` absent from ``source`` (a file's path): the labels
    the file holds (:func:`marker_labels`; the ``kept`` ones where it does not tell), the
    first :data:`LISTED_LABELS` of them."""
    held = marker_labels(source) if source else None
    held = list(kept) if held is None else held
    if not held:
        return f"no marker {label!r} (the file holds none)"
    listed = ", ".join(held[:LISTED_LABELS]) + (", ..." if len(held) > LISTED_LABELS else "")
    return (f"no marker {label!r} (the file holds {len(held)}: {listed}; "
            "--labels landmark=LABEL or --markers names the ones to use)")


def _trc_labels(lines: list[str]) -> list[str]:
    """The marker labels of a TRC file's fourth line (after its Frame# and Time columns)."""
    return [n.strip() for n in lines[3].split("\t")[2:] if n.strip()]


def _trc_header_of(lines: list[str]) -> dict:
    """The keys and values of a TRC file's second and third lines (``DataRate``,
    ``NumFrames``, ``Units``...); empty where there are fewer lines."""
    if len(lines) < 3:
        return {}
    return dict(zip([k.strip() for k in lines[1].split("\t")],
                    [v.strip() for v in lines[2].split("\t")], strict=False))


def _trc_header(path: Path) -> dict:
    """:func:`_trc_header_of` the first lines of a TRC file."""
    with open(path, encoding="utf-8", errors="replace") as handle:
        return _trc_header_of([line.rstrip("\r\n")
                               for line, _ in zip(handle, range(3), strict=False)])


def _trc_extent(path: Path) -> tuple[int, float] | None:
    """NumFrames and DataRate of a TRC header (None where the header lacks them)."""
    header = _trc_header(path)
    try:
        frames = int(header["NumFrames"])
        rate = float(header.get("DataRate") or header["CameraRate"])
    except (KeyError, ValueError):
        return None
    return (frames, rate) if rate > 0 else None


def _coda_extent(path: Path) -> tuple[int, float] | None:
    """A CODA-style export's rows and rate estimated from its first 64 KiB, their rows'
    time steps and length, and the file's size (the rows to about 10 %: they grow longer
    as the time column's digits do), in no time; None where they do not tell."""
    import io

    with open(path, "rb") as handle:
        head = handle.read(1 << 16)
    complete = head[:head.rfind(b"\n") + 1] if len(head) == 1 << 16 else head
    try:
        layout = _coda_layout(path, labels=())
        time = pd.read_csv(io.BytesIO(complete), sep=layout.sep, usecols=[layout.wanted[0]])
    except (ArmtrackError, pd.errors.ParserError, pd.errors.EmptyDataError, ValueError):
        return None
    steps = np.diff(time.iloc[:, 0].to_numpy(dtype=float))
    if len(steps) == 0 or not np.median(steps) > 0:
        return None
    rows = len(steps) + 1
    size = path.stat().st_size
    rows = rows if size <= len(complete) else size * rows / len(complete)
    return int(round(rows)), float(1.0 / np.median(steps))
