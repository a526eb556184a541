"""Optical marker data: one table type and readers for C3D, CODA-style TSV, TRC, BIDS-Motion.

Every reader returns a :class:`MarkerTable`: positions in metres, NaN where a marker is
occluded (or its C3D residual is negative), the system's own frame and clock.
"""

from __future__ import annotations

from collections.abc import Collection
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
            raise ArmtrackError(self.source or "markers", f"no marker {label!r} "
                                f"(has: {', '.join(self.labels) or 'none'})")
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
    """Markers of a C3D file (``ezc3d``): POINT RATE, LABELS, UNITS; negative residual = NaN.

    ``labels``: keep only these markers (ezc3d still reads the whole file).
    """
    import ezc3d

    path = Path(path)
    if not path.exists():
        raise ArmtrackError(path, "file not found")
    try:
        c3d = ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises plain RuntimeError/IOError on bad files
        raise ArmtrackError(path, f"cannot read C3D ({exc})") from None
    point = c3d["parameters"]["POINT"]
    rate = float(np.atleast_1d(point["RATE"]["value"])[0])
    names = [label.strip() for label in point["LABELS"]["value"]]
    unit = point["UNITS"]["value"][0] if "UNITS" in point else "mm"
    factor = _unit_factor(unit, path)
    kept = [i for i, label in enumerate(names) if _keeps(labels, label)]
    data = np.array(c3d["data"]["points"][:3, kept], dtype=float) * factor  # (3, M, N)
    residuals = c3d["data"]["meta_points"]["residuals"][0][kept]
    data[:, residuals < 0] = np.nan
    positions = {names[i]: data[:, k, :].T for k, i in enumerate(kept)}
    return MarkerTable(rate, positions, str(path), {"units": unit})


def write_c3d(path: str | Path, table: MarkerTable, unit: str = "mm") -> Path:
    """Write markers to a C3D file (NaN frames marked missing)."""
    import ezc3d

    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [table.sampling_frequency]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(table.labels)
    c3d.add_parameter("POINT", "UNITS", unit)
    factor = _unit_factor(unit, path)
    points = np.ones((4, len(table.labels), table.n_frames))
    for i, label in enumerate(table.labels):
        points[:3, i, :] = table.positions[label].T / factor
    c3d["data"]["points"] = points
    c3d.write(str(path))
    return Path(path)


def read_coda_tsv(path: str | Path, unit: str | None = None,
                  labels: Collection[str] | None = None) -> MarkerTable:
    """A CODA-style export: a time column (s) then ``<marker>_x/_y/_z`` columns.

    Tab- or comma-separated with one header row; the unit comes from ``unit``, else from a
    ``(mm)``-style suffix in the header, else mm (CODA's default).  The rate is taken from
    the time column.  ``labels``: read only these markers' columns.
    """
    path = Path(path)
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
    try:
        frame = pd.read_csv(path, sep=sep, na_values=["", "n/a", "NaN", "-"], usecols=wanted)
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise ArmtrackError(path, f"cannot parse ({exc})") from None
    columns = [columns[i] for i in wanted]
    frame.columns = columns
    t = frame[time_column].to_numpy(dtype=float)
    steps = np.diff(t)
    if len(steps) == 0 or not np.all(steps > 0):
        raise ArmtrackError(path, "time column is not strictly increasing")
    rate = float(1.0 / np.median(steps))
    factor = _unit_factor(unit or (header_unit if header_unit not in (None, "s") else "mm"),
                          path)
    positions = {}
    for c in columns:
        if c.endswith("_x"):
            label = c[:-2]
            needed = [f"{label}_{a}" for a in "xyz"]
            if not all(n in frame.columns for n in needed):
                raise ArmtrackError(path, f"marker {label!r} lacks a _y or _z column")
            try:
                positions[label] = frame[needed].to_numpy(dtype=float) * factor
            except ValueError:
                raise ArmtrackError(path, f"non-numeric values for marker {label!r}") from None
    if not positions:
        raise ArmtrackError(path, "no <marker>_x/_y/_z columns")
    return MarkerTable(rate, positions, str(path), {"units": unit or header_unit or "mm"})


def read_trc(path: str | Path, labels: Collection[str] | None = None) -> MarkerTable:
    """An OpenSim TRC file (tab separated; header with DataRate and Units; 2 label rows).

    ``labels``: read only these markers' columns.
    """
    path = Path(path)
    if not path.exists():
        raise ArmtrackError(path, "file not found")
    with open(path, encoding="utf-8", errors="replace") as handle:
        lines = [line.rstrip("\r\n") for line, _ in zip(handle, range(6), strict=False)]
    if len(lines) < 6:
        raise ArmtrackError(path, "truncated TRC file (needs 5 header lines and data)")
    keys = lines[1].split("\t")
    values = lines[2].split("\t")
    header = dict(zip([k.strip() for k in keys], [v.strip() for v in values], strict=False))
    try:
        rate = float(header.get("DataRate") or header["CameraRate"])
    except (KeyError, ValueError):
        raise ArmtrackError(path, "TRC header lacks DataRate") from None
    factor = _unit_factor(header.get("Units", "mm"), path)
    names = [n.strip() for n in lines[3].split("\t")]
    found = [n for n in names[2:] if n]
    width = 2 + 3 * len(found)
    kept = [k for k, label in enumerate(found) if _keeps(labels, label)]
    columns = [0, 1] + [2 + 3 * k + a for k in kept for a in range(3)]
    # the data rows straight from the file, only the kept markers' columns parsed
    table = pd.read_csv(path, sep="\t", header=None, skiprows=5, usecols=columns,
                        names=range(width), skipinitialspace=True, dtype=str,
                        skip_blank_lines=True, encoding="utf-8", encoding_errors="replace")
    table = table[table.notna().any(axis=1)]  # whitespace-only lines
    numbers = table.apply(pd.to_numeric, errors="coerce")
    bad = numbers.isna() & table.notna() & (table.apply(lambda c: c.str.strip()) != "")
    if bad.to_numpy().any():
        i, j = np.argwhere(bad.to_numpy())[0]
        raise ArmtrackError(path, f"non-numeric value {table.iat[i, j].strip()!r} at data row "
                            f"{i + 1}")
    data = numbers.to_numpy(dtype=float)
    positions = {found[k]: data[:, 2 + 3 * n:5 + 3 * n] * factor for n, k in enumerate(kept)}
    return MarkerTable(rate, positions, str(path), {"units": header.get("Units", "mm")})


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
    marker's array made once at its full length: the parts are not held beside their
    concatenation, and the heap is not left fragmented by them (an hour at 200 Hz: 290 MB
    resident for 140 MB of positions when the parts were joined).  ``progress``: a
    progress bar (tqdm) over the frames of a file longer than :data:`READ_ROWS` frames;
    None: where stderr is a terminal.
    """
    import sys

    from tqdm import tqdm

    from armtrack.io.bids import count_rows, iter_motion

    expected = count_rows(path)
    show = (sys.stderr.isatty() if progress is None else progress) and expected > READ_ROWS
    positions: dict[str, np.ndarray] = {}
    rate, source, filled = None, str(path), 0
    bar = tqdm(total=expected, desc="reading markers", unit="frame", disable=not show,
               mininterval=0.5)
    for chunk in iter_motion(path, READ_ROWS, labels):  # only the kept points parsed
        table = from_recording(chunk)
        rate, source = table.sampling_frequency, table.source
        rows = table.n_frames
        for label, values in table.positions.items():
            target = positions.get(label)
            if target is None:
                target = positions[label] = np.empty((max(expected, rows), 3))
            elif filled + rows > len(target):  # more rows than counted: grow (not expected)
                target = positions[label] = np.concatenate([target[:filled], values])
                continue
            target[filled:filled + rows] = values
        filled += rows
        bar.update(rows)
    bar.close()
    if rate is None:
        raise ArmtrackError(path, "no samples (empty file)")
    return MarkerTable(rate, {label: values[:filled] for label, values in positions.items()},
                       source)


def read_markers(path: str | Path, labels: Collection[str] | None = None, *,
                 progress: bool | None = False) -> MarkerTable:
    """Any supported optical file, by name: ``.c3d``, ``.trc``, ``*_motion.tsv``, ``.tsv/.csv``.

    ``labels``: keep only these markers (a validation needs a handful of a lab's set); the
    text formats then parse only their columns, the C3D is still read whole by ezc3d.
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
