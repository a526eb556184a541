"""The ``armtrack track`` table read back: joint positions and angles of a tracked arm."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from armtrack.core.errors import ArmtrackError

JOINTS = ("wrist", "elbow", "shoulder")


@dataclass
class TrackedArm:
    """What validation needs of a tracked arm (a :class:`~armtrack.tracking.TrackResult`
    has the same attributes and serves as well).

    Attributes
    ----------
    time : ndarray (N,)
        s, strictly increasing.
    wrist, elbow, shoulder : ndarray (N, 3)
        m, the tracker's world frame.
    elbow_flexion, forearm_rotation : ndarray (N,) or None
        rad; None where the table has no such column.
    source : str or None
        The file it came from, for messages and the test name.
    side : str or None
        ``right`` or ``left`` as the table's JSON sidecar says, None without one.
    """

    time: np.ndarray
    wrist: np.ndarray
    elbow: np.ndarray
    shoulder: np.ndarray
    elbow_flexion: np.ndarray | None = None
    forearm_rotation: np.ndarray | None = None
    source: str | None = None
    side: str | None = None


def read_track_table(path: str | Path) -> TrackedArm:
    """Read a TSV written by ``armtrack track`` (positions m, angles deg -> rad), and the arm
    its JSON sidecar names.

    Errors (ArmtrackError naming the file): missing, unparsable, lacking the time or
    position columns, a time column that does not increase.
    """
    path = Path(path)
    columns = _track_columns(path)
    try:
        # only what validation compares is parsed (an hour at 100 Hz has 17 columns)
        table = pd.read_csv(path, sep="\t", usecols=columns)
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise ArmtrackError(path, f"cannot parse ({exc})") from None
    arm = _tracked_arm(table, path)
    steps = np.diff(arm.time)
    if len(steps) < 2 or not np.all(steps > 0):
        raise ArmtrackError(path, "time column is not strictly increasing")
    return arm


def iter_track_table(path: str | Path, rows: int):
    """:func:`read_track_table` ``rows`` rows at a time (a long recording in bounded
    memory): TrackedArm parts in order, the same errors (the time checked across the
    parts too)."""
    path = Path(path)
    columns = _track_columns(path)
    last, total = -np.inf, 0
    try:
        for table in pd.read_csv(path, sep="\t", usecols=columns, chunksize=rows):
            if not len(table):
                continue
            arm = _tracked_arm(table, path)
            if not np.all(np.diff(np.concatenate([[last], arm.time])) > 0):
                raise ArmtrackError(path, "time column is not strictly increasing")
            last, total = arm.time[-1], total + len(arm.time)
            yield arm
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise ArmtrackError(path, f"cannot parse ({exc})") from None
    if total < 3:
        raise ArmtrackError(path, "time column is not strictly increasing")


def _track_columns(path: Path) -> list[str]:
    """The columns validation reads of a track table; ArmtrackError when it is missing or
    lacks the time or a position column."""
    if not path.exists():
        raise ArmtrackError(path, "file not found")
    needed = ["time"] + [f"{j}_{a}" for j in JOINTS for a in "xyz"]
    try:
        header = list(pd.read_csv(path, sep="\t", nrows=0).columns)
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise ArmtrackError(path, f"cannot parse ({exc})") from None
    missing = [c for c in needed if c not in header]
    if missing:
        raise ArmtrackError(path, f"not an armtrack track table: lacks {', '.join(missing)}")
    return needed + [c for c in ("elbow_flexion", "forearm_rotation") if c in header]


def _tracked_arm(table: pd.DataFrame, path: Path) -> TrackedArm:
    def angle(name):
        return np.deg2rad(table[name].to_numpy(dtype=float)) if name in table else None

    return TrackedArm(time=table["time"].to_numpy(dtype=float),
                      **{j: table[[f"{j}_{a}" for a in "xyz"]].to_numpy(dtype=float)
                         for j in JOINTS},
                      elbow_flexion=angle("elbow_flexion"),
                      forearm_rotation=angle("forearm_rotation"), source=str(path),
                      side=_sidecar_side(path))


def _sidecar_side(table: Path) -> str | None:
    """The arm the table's JSON sidecar names (``TrackedArm``), None without one."""
    sidecar = track_sidecar_path(table)
    if not sidecar.exists():
        return None
    try:
        side = json.loads(sidecar.read_text(encoding="utf-8")).get("TrackedArm")
    except (json.JSONDecodeError, AttributeError):
        raise ArmtrackError(sidecar, "not a JSON object") from None
    if side not in (None, "right", "left"):
        raise ArmtrackError(sidecar, f"TrackedArm {side!r} is neither left nor right")
    return side


def track_sidecar_path(table: str | Path) -> Path:
    """The JSON beside a track table: ``OUT.json`` for ``OUT.tsv``."""
    return Path(table).with_suffix(".json")


def track_repetitions_path(table: str | Path) -> Path:
    """The repetitions' TSV beside a track table: ``OUT_repetitions.tsv`` for ``OUT.tsv``,
    and for a BIDS name's ``_track`` suffix the suffix ``_repetitions``
    (``sub-01_task-reaching_desc-armtrack_repetitions.tsv``)."""
    table = Path(table)
    return table.with_name(f"{table.stem.removesuffix('_track')}_repetitions.tsv")


def track_outputs(table: str | Path) -> tuple[Path, Path, Path]:
    """Every file ``track`` writes for the table ``table``: the table, its JSON sidecar and
    its repetitions' TSV (none of them may exist before it writes)."""
    return Path(table), track_sidecar_path(table), track_repetitions_path(table)


def write_track_repetitions(table: str | Path, repetitions: pd.DataFrame) -> Path | None:
    """Write ``repetitions`` (one row per repetition and angle,
    :meth:`armtrack.tracking.repetitions.Repetitions.table`) as the TSV beside the track
    table, four decimals; nothing where there are none.  Returns its path, or None."""
    if not len(repetitions):
        return None
    path = track_repetitions_path(table)
    repetitions.to_csv(path, sep="\t", index=False, float_format="%.4f")
    return path


def write_track_sidecar(table: str | Path, fields: dict) -> Path:
    """Write ``fields`` (which arm the table describes and how it was tracked, e.g.
    ``TrackInfo.sidecar()``) as the JSON beside the track table; returns its path."""
    sidecar = track_sidecar_path(table)
    sidecar.write_text(json.dumps(fields, indent=2) + "\n", encoding="utf-8")
    return sidecar
