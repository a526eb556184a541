"""File importers: Xsens MT Manager ASCII exports and raw Xbus logs into armtrack's formats."""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np
import pandas as pd

from armtrack.core.errors import ArmtrackError
from armtrack.io import bids, xbus
from armtrack.io.arm_side import SIDE_FIELD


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
    if not path.exists():
        raise ArmtrackError(path, "file not found")
    text = path.read_text(encoding="utf-8", errors="replace")
    lines = text.splitlines()
    header, body_start = {}, 0
    for i, line in enumerate(lines):
        if line.startswith("//"):
            key, _, value = line[2:].partition(":")
            header[key.strip()] = value.strip()
            body_start = i + 1
        else:
            break
    if body_start >= len(lines):
        raise ArmtrackError(path, "no data table after the // header")
    try:
        table = pd.read_csv(io.StringIO("\n".join(lines[body_start:])), sep="\t",
                            na_values=[""], keep_default_na=True)
    except pd.errors.ParserError as exc:
        raise ArmtrackError(path, f"cannot parse the table ({exc})") from None
    table.columns = [str(c).strip() for c in table.columns]
    table = table.loc[:, ~table.columns.str.startswith("Unnamed")]
    return table, header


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
                     arm: str | None = None) -> Path:
    """Import one export per tracked point into a BIDS-Motion IMU recording.

    Parameters
    ----------
    files : list of path
        One MT Manager export per sensor, in the order of ``points``.
    out : path
        Dataset root.
    points : list of str, optional
        Tracked point names; ``upper_arm, forearm`` for two files, the file stem for one.
    """
    files = [Path(f) for f in files]
    if points is None:
        points = ["upper_arm", "forearm"] if len(files) == 2 else [f.stem for f in files]
    if len(points) != len(files):
        raise ArmtrackError(None, f"{len(files)} files but {len(points)} tracked point names")
    tracked, rate, length = {}, None, None
    for path, name in zip(files, points, strict=True):
        table, header = read_mtmanager(path)
        file_rate = mtmanager_rate(header, table, path)
        if rate is not None and not np.isclose(rate, file_rate):
            raise ArmtrackError(path, f"rate {file_rate:g} Hz differs from {rate:g} Hz")
        rate = file_rate
        point = mtmanager_point(table, name, path)
        n = len(table)
        length = n if length is None else min(length, n)
        tracked[name] = point
    for point in tracked.values():  # sensors that stopped at different samples
        for kind in ("acc", "gyr", "mag", "quat"):
            value = getattr(point, kind)
            if value is not None:
                setattr(point, kind, value[:length])
    recording = bids.Recording(
        sampling_frequency=rate, points=tracked, task=task, tracking_system="imu",
        metadata={"Manufacturer": "Xsens", "SoftwareVersions": "MT Manager export",
                  "TrackedPointsCount": len(tracked),
                  **({} if arm is None else {SIDE_FIELD: arm})})
    return bids.write_motion(bids.motion_path(out, subject, task, "imu"), recording,
                             overwrite=overwrite, units={"MAGN": "a.u."})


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
