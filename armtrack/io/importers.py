"""File importers: Xsens MT Manager ASCII exports and raw Xbus logs into armtrack's formats."""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from armtrack.core.errors import ArmtrackError
from armtrack.io import bids, xbus
from armtrack.io.arm_side import SIDE_FIELD

#: rows of an MT Manager export parsed at a time (an import holds a few such blocks, however
#: long the export)
READ_ROWS = 65_536


@dataclass
class _ExportHeader:
    """The ``//`` header of an MT Manager export."""

    #: ``//`` lines as key/value (e.g. ``"Update Rate": "100.0Hz"``)
    fields: dict
    #: lines before the column names: the ``//`` lines and any blank ones
    skipped_lines: int
    #: the ``//`` lines among them
    comment_lines: int


def _export_header(path: Path) -> _ExportHeader:
    """The header of an MT Manager export; ArmtrackError where the file is missing or holds
    no table after it."""
    if not path.exists():
        raise ArmtrackError(path, "file not found")
    fields, skipped, comments = {}, 0, 0
    with open(path, encoding="utf-8", errors="replace") as handle:
        for line in handle:
            if line.startswith("//"):
                key, _, value = line[2:].partition(":")
                fields[key.strip()] = value.strip()
                comments += 1
            elif line.strip():  # the column names
                return _ExportHeader(fields, skipped, comments)
            skipped += 1  # a header or blank line, skipped before the table
    raise ArmtrackError(path, "no data table after the // header")


def _parsed(path: Path, lines: int, **options):
    """``pandas.read_csv`` of the table after the header's ``lines`` (``options`` such as
    ``chunksize``, ``nrows``)."""
    try:
        return pd.read_csv(path, sep="\t", skiprows=lines, na_values=[""],
                           keep_default_na=True, encoding="utf-8",
                           encoding_errors="replace", **options)
    except pd.errors.ParserError as exc:
        raise ArmtrackError(path, f"cannot parse the table ({_one_line(exc)})") from None


def _one_line(exc: Exception) -> str:
    """An exception's message on one line (pandas' parser errors end in a newline)."""
    return " ".join(str(exc).split())


def _exported_columns(table: pd.DataFrame) -> pd.DataFrame:
    """The table with its column names stripped and pandas' unnamed (trailing tab) columns
    dropped."""
    table.columns = [str(c).strip() for c in table.columns]
    return table.loc[:, ~table.columns.str.startswith("Unnamed")]


def read_mtmanager(path: str | Path) -> tuple[pd.DataFrame, dict]:
    """An MT Manager ASCII export: ``//`` header lines, then a tab-separated table.

    Returns
    -------
    table : DataFrame
        The columns as exported (empty fields NaN).
    header : dict
        ``//`` lines as key/value (e.g. ``"Update Rate": "100.0Hz"``).
    """
    path = Path(path)
    header = _export_header(path)
    return _exported_columns(_parsed(path, header.skipped_lines)), header.fields


def iter_mtmanager(path: str | Path, rows: int | None = None,
                   most: int | None = None) -> Iterator[pd.DataFrame]:
    """The table of :func:`read_mtmanager`, ``rows`` rows at a time (:data:`READ_ROWS` by
    default; its first ``most`` rows only, where given)."""
    path = Path(path)
    reader = _parsed(path, _export_header(path).skipped_lines, chunksize=rows or READ_ROWS,
                     nrows=most)
    with reader:
        while True:
            try:
                block = next(reader)
            except StopIteration:
                return
            except pd.errors.ParserError as exc:
                raise ArmtrackError(path, f"cannot parse the table ({_one_line(exc)})") from None
            yield _exported_columns(block)


def export_rows(path: str | Path) -> int:
    """Rows of an export's table, counted without parsing it (its non-blank lines, less the
    ``//`` lines and the column names)."""
    path = Path(path)
    header = _export_header(path)
    return max(0, bids.count_rows(path) - header.comment_lines - 1)


def mtmanager_rate(header: dict, table: pd.DataFrame, path) -> float:
    """Sampling rate from the ``Update Rate`` header, else from SampleTimeFine (10 kHz)."""
    match = re.match(r"([0-9.]+)\s*Hz", header.get("Update Rate", ""))
    if match:
        return float(match.group(1))
    if "SampleTimeFine" in table:
        steps = np.diff(table["SampleTimeFine"].to_numpy(dtype=float))
        if len(steps) and np.nanmedian(steps) > 0:
            return 1e4 / float(np.nanmedian(steps))
    raise ArmtrackError(path, "no Update Rate in the header and no SampleTimeFine column")


def mtmanager_point(table: pd.DataFrame, name: str, path) -> bids.TrackedPoint:
    """ACCEL (Acc_*, m/s^2), GYRO (Gyr_*, rad/s), MAGN (Mag_*, arbitrary units: MT Manager
    normalises the field, only its direction matters) and orientation (Quat_q0..3, or
    Mat[r][c]) of one export."""
    point = bids.TrackedPoint(name)

    def triple(prefix):
        columns = [f"{prefix}_{a}" for a in "XYZ"]
        if all(c in table for c in columns):
            return table[columns].to_numpy(dtype=float)
        return None

    point.acc = triple("Acc")
    point.gyr = triple("Gyr")
    point.mag = triple("Mag")
    quat_cols = [f"Quat_q{k}" for k in range(4)]
    if all(c in table for c in quat_cols):
        point.quat = table[quat_cols].to_numpy(dtype=float)
    elif all(f"Mat[{r}][{c}]" in table for r in (1, 2, 3) for c in (1, 2, 3)):
        from scipy.spatial.transform import Rotation

        from armtrack.core.rotations import from_rotation

        mats = np.stack([[table[f"Mat[{r}][{c}]"].to_numpy(dtype=float) for c in (1, 2, 3)]
                         for r in (1, 2, 3)]).transpose(2, 0, 1)
        ok = np.all(np.isfinite(mats.reshape(len(mats), -1)), axis=1)
        quat = np.full((len(mats), 4), np.nan)
        # MT Manager's Mat[r][c] rotates sensor to global: columns are the sensor axes
        quat[ok] = from_rotation(Rotation.from_matrix(mats[ok]))
        point.quat = quat
    if point.acc is None and point.gyr is None and point.quat is None:
        raise ArmtrackError(path, "no Acc_*, Gyr_*, Mag_*, Quat_* or Mat[r][c] columns")
    return point


def import_mtmanager(files: list[str | Path], out: str | Path, *, subject: str, task: str,
                     points: list[str] | None = None, overwrite: bool = False,
                     arm: str | None = None, progress: bool | None = False) -> Path:
    """Import one export per tracked point into a BIDS-Motion IMU recording, in bounded
    memory: the exports are read :data:`READ_ROWS` rows at a time, once to choose each
    column's decimals (:func:`armtrack.io.bids.motion_decimals`) and once to write the rows
    (:func:`armtrack.io.bids.write_motion_blocks`: the same files as a whole-file import).
    Sensors that stopped at different samples are cut to the shortest.

    Parameters
    ----------
    files : list of path
        One MT Manager export per sensor, in the order of ``points``.
    out : path
        Dataset root.
    points : list of str, optional
        Tracked point names; ``upper_arm, forearm`` for two files, the file stem for one.
    overwrite : bool
        Replace an existing recording (refused otherwise).
    arm : {"right", "left"}, optional
        The arm, for the sidecar's ``TrackedArm``.
    progress : bool or None
        Show a progress bar (tqdm) over the rows; None: where stderr is a terminal.
    """
    files = [Path(f) for f in files]
    if points is None:
        points = ["upper_arm", "forearm"] if len(files) == 2 else [f.stem for f in files]
    if len(points) != len(files):
        raise ArmtrackError(None, f"{len(files)} files but {len(points)} tracked point names")
    target = bids.motion_path(out, subject, task, "imu")
    bids.check_targets(target, overwrite)
    rate = None
    for path in files:
        first = next(iter_mtmanager(path, rows=1000), None)
        if first is None:
            raise ArmtrackError(path, "no rows in the table")
        file_rate = mtmanager_rate(_export_header(path).fields, first, path)
        if rate is not None and not np.isclose(rate, file_rate):
            raise ArmtrackError(path, f"rate {file_rate:g} Hz differs from {rate:g} Hz")
        rate = file_rate
    length = min(export_rows(path) for path in files)
    metadata = {"Manufacturer": "Xsens", "SoftwareVersions": "MT Manager export",
                "TrackedPointsCount": len(files), **({} if arm is None else {SIDE_FIELD: arm})}
    units = {"MAGN": "a.u."}

    def blocks():
        readers = [iter_mtmanager(path, most=length) for path in files]
        for tables in zip(*readers, strict=False):
            rows = min(len(table) for table in tables)
            tracked = {name: _cut(mtmanager_point(table, name, path), rows)
                       for table, name, path in zip(tables, points, files, strict=True)}
            yield bids.Recording(sampling_frequency=rate, points=tracked, task=task,
                                 tracking_system="imu", metadata=metadata)

    return _write_in_two_passes(target, blocks, 2 * length, "row", progress,
                                ArmtrackError(files[0], "no rows in the table"),
                                out, "armtrack import mtmanager", overwrite=overwrite,
                                units=units)


def _write_in_two_passes(target: Path, blocks, total: int, unit: str, progress,
                         empty: ArmtrackError, out, generated_by: str, *, overwrite: bool,
                         units: dict | None = None) -> Path:
    """Write the recording ``blocks()`` yields (a generator function, read twice: once for
    each column's decimals, :func:`armtrack.io.bids.motion_decimals`, once to write the rows,
    :func:`armtrack.io.bids.write_motion_blocks`) to ``target``, with a progress bar of
    ``total`` ``unit`` s; ``empty`` raised where there is no block; then the dataset ``out``'s
    description where it is new."""
    from tqdm import tqdm

    peaks = None
    with tqdm(total=total, desc="importing", unit=unit, unit_scale=True,
              mininterval=0.5, disable=None if progress is None else not progress) as bar:
        for block in blocks():  # the columns' largest magnitudes choose their decimals
            _, columns = bids.motion_channels(block, units)
            with np.errstate(invalid="ignore"):
                peak = np.nanmax(np.abs(np.column_stack(columns)), axis=0, initial=0.0)
            peaks = peak if peaks is None else np.fmax(peaks, peak)
            bar.update(block.n_samples)
        if peaks is None:
            raise empty

        def counted():
            for block in blocks():
                yield block
                bar.update(block.n_samples)

        written = bids.write_motion_blocks(target, counted(), bids.motion_decimals(peaks),
                                           overwrite=overwrite, units=units)
    bids.ensure_dataset_description(out, generated_by)
    return written


def import_markers(path: str | Path, out: str | Path, *, subject: str = "01",
                   task: str = "imported", overwrite: bool = False, arm: str | None = None,
                   progress: bool | None = False) -> Path:
    """A lab's optical recording (C3D, TRC or CODA-style TSV/CSV) as a BIDS-Motion optical
    recording of the dataset ``out``: every marker a tracked point with POS channels, m, in
    the optical system's own frame and clock, NaN (``n/a``) where it was unseen.  Beside the
    IMU recording of the same subject and task, ``armtrack report`` and the validation
    notebook find it (``tracksys-optical``).

    Read a block of frames at a time (:func:`armtrack.io.markers.iter_markers`), twice: once
    for each column's decimals (:func:`armtrack.io.bids.motion_decimals`), once to write
    the rows (:func:`armtrack.io.bids.write_motion_blocks`), so memory follows the block.

    Parameters
    ----------
    path : str or Path
        The optical file.
    out : str or Path
        BIDS-Motion dataset folder.
    subject, task : str
        Labels of the recording written.
    overwrite : bool
        Refuse (ArmtrackError) to replace an existing recording unless True.
    arm : {"right", "left"}, optional
        The arm the markers are on, for the sidecar's ``TrackedArm``.
    progress : bool or None
        A progress bar (tqdm) over the frames; None: where stderr is a terminal.

    Returns
    -------
    Path
        The ``_motion.tsv`` written.
    """
    from armtrack.io.markers import iter_markers, marker_frame_count

    path = Path(path)
    if path.name.lower().endswith("_motion.tsv"):
        raise ArmtrackError(path, "a BIDS-Motion recording already: copy it into the "
                            "dataset instead")
    target = bids.motion_path(out, subject, task, "optical")
    bids.check_targets(target, overwrite)
    metadata = {"TaskDescription": f"optical markers imported from {path.name}",
                **({} if arm is None else {SIDE_FIELD: arm})}

    def blocks():
        for table in iter_markers(path, READ_ROWS):
            points = {label: bids.TrackedPoint(label, pos=values)
                      for label, values in table.positions.items()}
            if not points:
                raise ArmtrackError(path, "no markers in the file")
            yield bids.Recording(sampling_frequency=table.sampling_frequency, points=points,
                                 task=task, tracking_system="optical",
                                 metadata={**metadata, "TrackedPointsCount": len(points)})

    return _write_in_two_passes(target, blocks, 2 * (marker_frame_count(path) or 0), "frame",
                                progress, ArmtrackError(path, "no frames in the file"), out,
                                "armtrack import markers", overwrite=overwrite)


def _cut(point: bids.TrackedPoint, rows: int) -> bids.TrackedPoint:
    """``point`` with its signals cut to their first ``rows`` rows."""
    for kind in ("acc", "gyr", "mag", "quat"):
        value = getattr(point, kind)
        if value is not None:
            setattr(point, kind, value[:rows])
    return point


def decode_xbus_file(path: str | Path) -> tuple[pd.DataFrame, xbus.XbusParser]:
    """Every MTData2 packet of a raw Xbus byte log (see :func:`armtrack.io.xbus.packets_table`)."""
    path = Path(path)
    if not path.exists():
        raise ArmtrackError(path, "file not found")
    parser = xbus.XbusParser()
    messages = parser.feed(path.read_bytes())
    messages += parser.flush()
    if not messages:
        raise ArmtrackError(path, "no Xbus frames found (is this a raw Xbus log?)")
    return xbus.packets_table(messages), parser
