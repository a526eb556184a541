"""Validation of a tracked recording against an optical reference.

``validate(tracked, reference)`` puts both on the IMU clock and frame
(:mod:`armtrack.validation.sync`),
derives joint centres and angles from the markers (:mod:`armtrack.validation.joint_centres`) and
computes the paper's statistics (:mod:`armtrack.validation.stats`) overall, cycle by cycle and as
Bland-Altman limits; :func:`armtrack.reports.validation_files.write_validation` lays them out
like Tables 2-5 of the paper.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from armtrack.core.cycles import movement_cycles
from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.io.markers import MarkerTable
from armtrack.io.track_table import JOINTS
from armtrack.validation import joint_centres as jc
from armtrack.validation import stats, sync
from armtrack.validation.agreement import agreement_table, cycle_differences
from armtrack.validation.ranges import RANGE_COLUMNS, cycle_ranges, range_tables

ANGLES = ("elbow_flexion", "forearm_rotation")
START_SECONDS = 2.0


@dataclass
class Validation:
    """Everything a validation produced.

    Attributes
    ----------
    test : str
        Name of the test (task), e.g. ``"reaching"``.
    time : ndarray (N,)
        IMU time, s.
    tracked, reference : dict of str to ndarray
        Joint positions (N, 3) m in the IMU frame, and angles (N,) deg.  Of a recording
        validated in windows (:mod:`armtrack.validation.long_validation`), every
        ``sync["figure_step"]``-th sample (``time`` too): what the figures draw.
    positions, angles : DataFrame
        Tables laid out like the paper's (Test, Location/Quantity, Mean, S.D., RMS,
        Correlation, p-Value); positions in m, angles in deg.
    cycles : DataFrame
        Per-cycle statistics of each quantity.
    bland_altman : DataFrame
        Bias and limits of agreement per quantity and axis.
    sync : dict
        Lag (s), its correlation, the signal used, the fitted transform.
    lag : sync.Lag or None
        The clock offset with the correlation curve it was read from.
    agreement : DataFrame
        Agreement for repeated measures, per joint axis and angle
        (:func:`armtrack.validation.agreement.agreement_table`): the statistics to report;
        the paper-style tables are for comparison with Zhou et al.
    cycle_differences : DataFrame
        The mean difference of every cycle per joint axis and angle, and every cycle's
        range-of-motion difference (quantity ``"range"``): what a study pools.
    ranges : DataFrame
        Each cycle's range of motion of each angle by both systems, deg
        (:mod:`armtrack.validation.ranges`); empty without cycles.
    """

    test: str
    time: np.ndarray
    tracked: dict
    reference: dict
    positions: pd.DataFrame
    angles: pd.DataFrame
    cycles: pd.DataFrame
    bland_altman: pd.DataFrame
    sync: dict = field(default_factory=dict)
    lag: sync.Lag | None = None
    agreement: pd.DataFrame = field(default_factory=pd.DataFrame)
    cycle_differences: pd.DataFrame = field(default_factory=pd.DataFrame)
    ranges: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=RANGE_COLUMNS))


@dataclass
class TableRows:
    """The rows of a :class:`Validation`'s tables, gathered as the compared series are done
    (whole, :func:`validate`, or a block at a time,
    :mod:`armtrack.validation.long_validation`): one layout for both.

    Attributes
    ----------
    test : str
        The ``Test`` column.
    """

    test: str
    positions: list = field(default_factory=list)
    angles: list = field(default_factory=list)
    cycles: list = field(default_factory=list)
    bland_altman: list = field(default_factory=list)

    def position(self, joint: str, statistics) -> None:
        """A joint's row of :data:`armtrack.validation.stats.STAT_COLUMNS` (m), averaged
        over its axes."""
        self.positions.append({"Test": self.test, "Location": joint.capitalize(),
                               **{c: float(statistics[c]) for c in stats.STAT_COLUMNS}})

    def angle(self, key: str, statistics) -> None:
        """An angle's row of :data:`armtrack.validation.stats.STAT_COLUMNS` (deg)."""
        self.angles.append({"Test": self.test, "Quantity": key.replace("_", " "),
                            **{c: statistics[c] for c in stats.STAT_COLUMNS}})

    def limits(self, quantity: str, axis: str, bias: float, lower: float, upper: float,
               unit: str) -> None:
        """A Bland-Altman row: bias and 95 % limits of agreement, in ``unit``."""
        self.bland_altman.append({"quantity": quantity, "axis": axis, "bias": bias,
                                  "lower": lower, "upper": upper, "unit": unit})

    def per_cycle(self, quantity: str, table: pd.DataFrame) -> None:
        """A quantity's statistics per movement cycle (rows of
        :func:`armtrack.validation.stats.cycle_agreement`)."""
        table.insert(0, "quantity", quantity)
        self.cycles.append(table)

    def tables(self) -> dict:
        """``positions``, ``angles``, ``cycles`` and ``bland_altman`` as
        :class:`Validation` holds them."""
        return {"positions": pd.DataFrame(self.positions),
                "angles": pd.DataFrame(self.angles,
                                       columns=["Test", "Quantity", *stats.STAT_COLUMNS]),
                "cycles": (pd.concat(self.cycles, ignore_index=True) if self.cycles
                           else pd.DataFrame()),
                "bland_altman": pd.DataFrame(self.bland_altman)}


def _sync_signal(tracked, fs: float, angles: dict):
    """A frame-invariant signal for the lag: elbow flexion, else wrist speed."""
    imu = getattr(tracked, "elbow_flexion", None)
    if imu is not None and "elbow_flexion" in angles:
        if np.nanmax(imu) - np.nanmin(imu) > np.deg2rad(10):
            return "elbow_flexion", imu, angles["elbow_flexion"]
    return "wrist_speed", path_speed(tracked.wrist, fs, fs / 2.5), None


def path_speed(path: np.ndarray, fs: float, cutoff: float) -> np.ndarray:
    """Speed (N,) m/s of a path (N, 3) m sampled at ``fs`` Hz: the path's gaps filled
    linearly, low-passed at ``cutoff`` Hz, differentiated; NaN where the path had a gap."""
    from armtrack.core.signals import lowpass

    ok = np.all(np.isfinite(path), axis=1)
    t = np.arange(len(path))
    filled = np.column_stack([np.interp(t, t[ok], path[ok, k]) for k in range(3)])
    smooth = lowpass(filled, fs, cutoff)
    speed = np.linalg.norm(np.gradient(smooth, 1.0 / fs, axis=0), axis=1)
    speed[~ok] = np.nan
    return speed


def validate(tracked, reference: MarkerTable, *,
             direct: dict | None = None, labels: dict | None = None, test: str | None = None,
             shoulder_centre: str = "acromion", max_lag: float = 3.0,
             periodic: bool = True, side: str | None = None) -> Validation:
    """Compare a tracked arm with an optical reference.

    Parameters
    ----------
    tracked : TrackedArm or TrackResult
        ``time`` (N,) s, ``wrist``/``elbow``/``shoulder`` (N, 3) m, and optionally
        ``elbow_flexion``/``forearm_rotation`` (N,) rad (see
        :func:`armtrack.io.track_table.read_track_table` for a ``track`` TSV).
    reference : MarkerTable
        Optical markers (:func:`armtrack.io.markers.read_markers` reads C3D, TRC,
        CODA-style TSV and BIDS-Motion).
    direct : dict, optional
        Joint centre to marker label with no anatomical offset (``--markers``).
    labels : dict, optional
        Landmark to marker label for the default joint-centre model.
    test : str, optional
        Name in the tables; from the file names' ``task`` entity by default.
    shoulder_centre : {"acromion", "functional"}
    max_lag : float
        Clock-offset search window, s.
    periodic : bool
        Also analyse cycle by cycle.
    side : {"right", "left"}, optional
        The arm, for the joint centres' offsets and the forearm rotation's sign; by default
        the tracked arm's (``tracked.side``: a track table's JSON sidecar says it), else
        right.
    """
    from armtrack.io.bids import parse_entities

    steps = np.diff(tracked.time)
    fs = float(1.0 / np.median(steps))
    source = reference.source or "optical reference"
    test = test or parse_entities(getattr(tracked, "source", None) or "").get("task") or \
        parse_entities(source).get("task") or "test"
    optical_fs, optical_frames = reference.sampling_frequency, reference.n_frames
    start_frames = int(START_SECONDS * optical_fs)
    side = side or getattr(tracked, "side", None) or "right"
    centres = jc.joint_centres(reference, labels, direct=direct, shoulder=shoulder_centre,
                               start=start_frames, side=side)
    marker_angles = (jc.direct_marker_angles(reference, centres, direct, start_frames, side)
                     if direct else jc.marker_angles(reference, centres, labels, start_frames,
                                                     side))
    # the markers are done with: a caller that handed them over (the CLI) gets their
    # memory back before the comparison needs its own (a long recording's largest part)
    del reference
    method = centres.method

    name, imu_signal, optical_signal = _sync_signal(tracked, fs, marker_angles)
    if optical_signal is None:
        optical_signal = path_speed(centres.wrist, optical_fs, fs / 2.5)
    lag = sync.estimate_lag(imu_signal, fs, optical_signal, optical_fs,
                            max_lag=max_lag, source=source)
    del optical_signal, imu_signal
    n = len(tracked.time)
    if optical_frames / optical_fs < (n / fs) + lag.seconds - 1e-9:
        warnings.warn(f"{source}: the reference ends before the IMU recording "
                      f"({optical_frames / optical_fs:.2f} s of optical data, "
                      f"IMU needs {(n / fs) + lag.seconds:.2f} s); only the overlap is "
                      "compared", ArmtrackWarning, stacklevel=2)
    reference_joints = {j: sync.on_imu_clock(getattr(centres, j), optical_fs,
                                             lag.seconds, fs, n) for j in JOINTS}
    del centres
    reference_angles = {}
    for key in list(marker_angles):
        resampled = sync.on_imu_clock(marker_angles.pop(key)[:, None], optical_fs,
                                      lag.seconds, fs, n)[:, 0]
        reference_angles[key] = np.rad2deg(resampled)
    tracked_joints = {j: np.asarray(getattr(tracked, j), dtype=float) for j in JOINTS}
    valid = np.all([np.all(np.isfinite(reference_joints[j]), axis=1) for j in JOINTS], axis=0)
    if valid.sum() < 10:
        raise ArmtrackError(source, "no overlap between the recordings after synchronisation")
    rotation, translation, reference_joints = sync.align(tracked_joints, reference_joints, valid)
    tracked_angles = {k: np.rad2deg(getattr(tracked, k)) for k in ANGLES
                      if getattr(tracked, k, None) is not None}

    rows = TableRows(test)
    cycles, driver = [], None
    if periodic:
        driver, cycles = movement_cycles(
            np.where(valid[:, None], reference_joints["wrist"], np.nan), reference_angles, fs,
            int(START_SECONDS * fs))
    for joint in JOINTS:
        rows.position(joint, stats.agreement(tracked_joints[joint], reference_joints[joint]))
        ba = stats.bland_altman(tracked_joints[joint], reference_joints[joint])
        for axis, r in zip("xyz", ba.itertuples(), strict=True):
            rows.limits(joint, axis, r.bias, r.lower, r.upper, "m")
        if cycles:
            rows.per_cycle(joint, stats.cycle_agreement(tracked_joints[joint],
                                                        reference_joints[joint], cycles))
    for key in ANGLES:
        if key in tracked_angles and key in reference_angles:
            rows.angle(key, stats.agreement(tracked_angles[key], reference_angles[key]))
            ba = stats.bland_altman(tracked_angles[key], reference_angles[key])
            rows.limits(key, "-", ba.bias[0], ba.lower[0], ba.upper[0], "deg")
            if cycles:
                rows.per_cycle(key, stats.cycle_agreement(tracked_angles[key],
                                                          reference_angles[key], cycles))
    ranged = range_tables(test, [cycle_ranges(key, tracked_angles[key], reference_angles[key],
                                              cycles)
                                 for key in ANGLES
                                 if key in tracked_angles and key in reference_angles])
    both_tracked = {**tracked_joints, **tracked_angles}
    both_reference = {**reference_joints, **reference_angles}
    return Validation(
        test=test, time=np.asarray(tracked.time, dtype=float),
        tracked=both_tracked, reference=both_reference,
        **rows.tables(),
        sync={"lag_s": lag.seconds, "correlation": lag.correlation, "signal": name,
              "rotation_imu_from_reference": rotation.tolist(),
              "translation_imu_from_reference_m": translation.tolist(),
              "samples_compared": int(valid.sum()), "cycles": len(cycles),
              "cycle_signal": driver,
              "joint_centres": method, "reference": source},
        lag=lag,
        agreement=with_rows(agreement_table(test, both_tracked, both_reference, cycles, fs),
                            ranged.agreement),
        cycle_differences=with_rows(cycle_differences(test, both_tracked, both_reference,
                                                      cycles, fs), ranged.differences),
        ranges=ranged.ranges,
    )


def with_rows(table: pd.DataFrame, rows: list[dict]) -> pd.DataFrame:
    """``table`` with ``rows`` (dicts of its columns) appended."""
    if not rows:
        return table
    return pd.concat([table, pd.DataFrame(rows, columns=table.columns)], ignore_index=True)
