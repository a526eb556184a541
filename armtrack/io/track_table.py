"""The ``armtrack track`` table read back: joint positions and angles of a tracked arm."""

from __future__ import annotations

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
    """

    time: np.ndarray
    wrist: np.ndarray
    elbow: np.ndarray
    shoulder: np.ndarray
    elbow_flexion: np.ndarray | None = None
    forearm_rotation: np.ndarray | None = None
    source: str | None = None


def read_track_table(path: str | Path) -> TrackedArm:
    """Read a TSV written by ``armtrack track`` (positions m, angles deg -> rad).

    Errors (ArmtrackError naming the file): missing, unparsable, lacking the time or
    position columns, a time column that does not increase.
    """
    path = Path(path)
    if not path.exists():
        raise ArmtrackError(path, "file not found")
    try:
        table = pd.read_csv(path, sep="\t")
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise ArmtrackError(path, f"cannot parse ({exc})") from None
    needed = ["time"] + [f"{j}_{a}" for j in JOINTS for a in "xyz"]
    missing = [c for c in needed if c not in table.columns]
    if missing:
        raise ArmtrackError(path, f"not an armtrack track table: lacks {', '.join(missing)}")
    time = table["time"].to_numpy(dtype=float)
    steps = np.diff(time)
    if len(steps) < 2 or not np.all(steps > 0):
        raise ArmtrackError(path, "time column is not strictly increasing")

    def angle(name):
        return np.deg2rad(table[name].to_numpy(dtype=float)) if name in table else None

    return TrackedArm(time=time,
                      **{j: table[[f"{j}_{a}" for a in "xyz"]].to_numpy(dtype=float)
                         for j in JOINTS},
                      elbow_flexion=angle("elbow_flexion"),
                      forearm_rotation=angle("forearm_rotation"), source=str(path))
