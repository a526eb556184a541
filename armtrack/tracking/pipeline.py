"""Two-IMU arm tracking: from a BIDS-Motion IMU recording to joint positions and angles.

Methods
-------
``armtrack`` (default)
    Offline VQF per sensor (9D, mid-step rates; 6D without magnetometer), rolls from the
    start pose and elbow flexion, the segment frames from the elbow's flexion and pronation
    axes fitted to the motion where the fit holds (:mod:`armtrack.tracking.elbow_axes`),
    the upper arm turned about its long axis by the twist its sensor's skin misses where the
    motion shows that lag (humeral rotation with the elbow bent),
    then the paper's eqs. 4-5 and the joint angles.  Without a magnetometer (6D) the two
    sensors' headings differ and drift: the forearm's is brought onto the upper arm's by
    the elbow's two-degree-of-freedom constraint, window by window
    (:mod:`armtrack.tracking.relative_heading`), and where the motion does not show it
    (the forearm near the vertical throughout, or two headings fitting equally) the hinge
    constraint's smooth correction is applied as before
    (:func:`calibration.hinge_heading_correction`).  With a magnetometer neither: on IMUs
    synthesised from a real elbow's markers the hinge correction made 9D flexion worse
    (0.9 -> 2.2 deg RMS) (reports/benchmarks.md).
``vqf``
    Plain VQF + kinematics: offline VQF fed the raw rates, the same roll calibration, no
    hinge correction.  The baseline we must beat.
``zhou2008``
    The paper's pipeline: accelerometer low-pass 10 Hz and gyroscope high-pass 0.05 Hz
    (zero phase), strapdown integration from the static start (eq. 2), eqs. 4-5, rolls as
    the paper has them (sensor axes taken as the segment axes; relative roll from the start).

Shoulder translation (see :mod:`armtrack.tracking.shoulder`): armtrack's smoother by default
(its prior following the shoulder rhythm where that explains the shoulder's acceleration,
held still where the path explains none of it), the paper's λ estimator for ``zhou2008``
(needs a λ calibration), or held fixed.  Positions are in
world axes (ENU with a magnetometer) with the origin at the start position of the shoulder.

Either arm: a left arm is tracked as its mirror image, a right arm, and the result mirrored
back (:mod:`armtrack.core.mirror`, as Wu et al. 2005 recommend for left shoulders).
"""

from __future__ import annotations

import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from armtrack.core import mirror, signals
from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.io import arm_side, bids
from armtrack.tracking import (
    calibration,
    elbow_axes,
    kinematics,
    lever_arms,
    orientation,
    range_of_motion,
    repetitions,
    shoulder,
    zhou2008,
)
from armtrack.tracking.axes_calibration import AxesCalibration
from armtrack.tracking.imu_checks import ImuChecks
from armtrack.tracking.lambda_calibration import LambdaCalibration
from armtrack.tracking.relative_heading import (
    RelativeHeading,
    forearm_heading,
    turned_forearm,
    warn_if_ambiguous,
)
from armtrack.tracking.upper_arm_axis import UpperArmAxis, humeral_rotation_axis

METHODS = ("armtrack", "vqf", "zhou2008")
#: what set the segment frames (TrackInfo.alignment), by the elbow axes' origin
ALIGNMENTS = {"fitted": "elbow axes", "calibration": "elbow axes of the calibration",
              "calibration and recording": "elbow axes, calibration refined"}
#: ... and where the fit was refused but its fit with the skin's lag gave the flexion axis
LAG_ALIGNMENT = "flexion axis with the skin's lag"
#: ... or the refused fit's pronation axis the forearm's long axis (the motion fixed it:
#: :attr:`~armtrack.tracking.elbow_axes.ElbowAxes.pronation_shown`)
PRONATION_ALIGNMENT = "pronation axis"
DEFAULT_METHOD = "armtrack"
#: :attr:`TrackInfo.forearm_axis` where nothing showed it
FOREARM_AXIS_ASSUMED = "sensor x axis"
#: :attr:`TrackInfo.upper_arm_axis` without a humeral rotation recording's
UPPER_ARM_AXIS_ASSUMED = "sensor x axis"
#: :attr:`TrackInfo.upper_arm_axis` where the recording's accelerations turned it
UPPER_ARM_AXIS_FROM_ACCELERATIONS = "accelerations"
#: what a user is told where the forearm's long axis was assumed (``armtrack track``)
FOREARM_AXIS_HINT = ("the forearm's long axis was taken as its sensor's x axis (the motion "
                     "did not show it: the forearm hardly rotates, or the fit of the elbow's "
                     "axes failed its checks), so a strap's tilt offsets elbow flexion by a "
                     "constant of a few degrees; an axes calibration of the same straps "
                     "removes the forearm's share (armtrack calibrate-axes on a forearm "
                     "rotation test, then --axes; --axes-from rotation with --all), and "
                     "with --humeral-rotation the upper arm's too")
SENSORS = ("upper_arm", "forearm")
POSITION_COLUMNS = [f"{j}_{a}" for j in ("wrist", "elbow", "shoulder") for a in "xyz"]
ANGLE_COLUMNS = ["elbow_flexion", "forearm_rotation"]
EXTRA_COLUMNS = ["shoulder_plane_of_elevation", "shoulder_elevation", "shoulder_axial_rotation",
                 "interpolated"]
TRACK_COLUMNS = ["time", *POSITION_COLUMNS, *ANGLE_COLUMNS, *EXTRA_COLUMNS]
SHOULDER_MODES = ("estimate", "lambda", "fixed")
DEFAULT_SHOULDER = {"armtrack": "estimate", "vqf": "fixed", "zhou2008": "lambda"}
MAX_INTERPOLATED_GAP = 0.2  # s


@dataclass
class TrackInfo:
    """How a recording was tracked: the calibration found and each stage's diagnostics.

    Attributes
    ----------
    method, shoulder : str
        Tracking method and shoulder mode used.
    upper_arm_roll, forearm_roll : float
        rad, each sensor's roll about its segment axis.
    roll_source : str
        What set the upper-arm roll: ``flexion`` (the elbow's flexion axis) or ``assumed``.
    elbow_axes : ElbowAxes or None
        The elbow's axes fitted to the motion (``armtrack``); the segment frames follow
        them where ``elbow_axes.plausible``, else its fit with the skin's lag gives the
        flexion axis where it can (``elbow_axes.lag_flexion_axis``), else the rolls alone.
    start_samples : int
        Samples of the static start window.
    heading_correction : ndarray (N,)
        rad, the turn of the forearm about the world vertical: its relative heading found by
        the elbow's constraint (``relative_headings``) and the hinge constraint's correction
        (0 where neither was applied).
    shoulder_weight : ndarray (N,)
        1/(m/s^2)^2, the shoulder smoother's weight of the measured shoulder acceleration
        (NaN where it did not run).
    shoulder_rest : ndarray (N,) bool
        Samples the smoother held at zero velocity.
    shoulder_fits : list of ShoulderFit
        How each gap-free stretch's shoulder path was found (empty unless the smoother
        ran).
    long_gaps_s : list of (float, float)
        Gaps too long to interpolate, start and end in s.
    rate_timing : str
        How the rates were read: ``interval`` or ``instant``.
    increments : str
        What the orientation filter was fed (:data:`INCREMENT_SOURCES`).
    side : str
        The arm tracked, ``right`` or ``left`` (:mod:`armtrack.io.arm_side`).  A left arm
        is tracked as its mirror image (:mod:`armtrack.core.mirror`): the rolls, elbow axes
        and shoulder fits describe that right arm.
    relative_headings : list of RelativeHeading
        The forearm's heading relative to the upper arm found for each gap-free stretch
        (:mod:`armtrack.tracking.relative_heading`; empty where it was not looked for, with
        a magnetometer); its turn is part of ``heading_correction``.
    upper_arm_lever : InPlaneAxis or None
        The upper arm's long axis within the flexion plane as the accelerations gave it
        (:mod:`armtrack.tracking.lever_arms`; None where it was not looked for: another
        method, an axes calibration's axis, an elbow that never flexed).
    gyro_bias : dict of ndarray (3,)
        rad/s, each gyroscope's bias taken off before VQF, in its sensor's frame as tracked
        (a left arm's mirrored): the static start's (:func:`start_gyro_biases`; ``armtrack``
        only, where the start was still).
    """

    method: str
    shoulder: str
    upper_arm_roll: float
    forearm_roll: float
    roll_source: str
    start_samples: int
    heading_correction: np.ndarray
    shoulder_weight: np.ndarray
    shoulder_rest: np.ndarray
    shoulder_fits: list = field(default_factory=list)
    long_gaps_s: list = field(default_factory=list)
    rate_timing: str = "interval"
    increments: str = "rate"
    elbow_axes: elbow_axes.ElbowAxes | None = None
    side: str = "right"
    relative_headings: list = field(default_factory=list)
    upper_arm_lever: lever_arms.InPlaneAxis | None = None
    gyro_bias: dict = field(default_factory=dict)

    @property
    def alignment(self) -> str:
        """What set the segment frames: ``elbow axes`` (fitted to this recording), ``elbow
        axes of the calibration`` (an axes calibration's, held), ``elbow axes, calibration
        refined`` (fitted here with the calibration's as prior), ``flexion axis with the
        skin's lag`` (the fit refused, its fit with the skin's lag giving the flexion axis:
        :attr:`~armtrack.tracking.elbow_axes.ElbowAxes.lag_flexion_axis`), ``pronation
        axis`` (the fit refused, its pronation axis, which the motion fixed, giving the
        forearm's long axis: :attr:`~armtrack.tracking.elbow_axes.ElbowAxes.pronation_shown`),
        both (joined by "and") or ``rolls``."""
        axes = self.elbow_axes
        if axes is not None and axes.plausible:
            return ALIGNMENTS[axes.origin]
        if axes is None:
            return "rolls"
        parts = [LAG_ALIGNMENT] * (axes.lag_flexion_axis is not None) + [
            PRONATION_ALIGNMENT] * axes.pronation_shown
        return " and ".join(parts) or "rolls"

    @property
    def alignment_refused(self) -> str:
        """Why the segment frames do not follow the elbow's axes fitted to this recording,
        in one line: the check the fit failed
        (:attr:`~armtrack.tracking.elbow_axes.ElbowAxes.refused`), or, for ``armtrack``, an
        elbow that never flexed enough to be fitted; empty where they do follow them, or
        where no fit was asked for (another method, ``fit_axes=False``)."""
        axes = self.elbow_axes
        if axes is None:
            if self.method == "armtrack" and self.roll_source == "assumed":
                return (f"the elbow never flexes by "
                        f"{np.rad2deg(calibration.MIN_FLEXION_FOR_ROLL):.0f} deg, which the "
                        "fit needs")
            return ""
        return "" if axes.plausible else axes.refused

    @property
    def forearm_axis(self) -> str:
        """Where the forearm's long axis in its sensor's frame came from: ``axes
        calibration`` (:func:`calibrate_axes`, given as ``axes_calibration``), ``this
        recording`` (its forearm rotated enough to show it: the fit's standard error within
        :data:`~armtrack.tracking.elbow_axes.PRONATION_AXIS_SD_MAX`) or ``sensor x
        axis`` (assumed).  Assumed, a strap's tilt within the flexion plane offsets elbow
        flexion by a constant (a few degrees; the robustness matrix's flexion errors are
        almost all such offsets, ``reports/benchmarks.md``)."""
        axes = self.elbow_axes
        if axes is not None and axes.pronation_shown:
            return "this recording"
        if axes is None or not axes.plausible:
            return FOREARM_AXIS_ASSUMED
        if axes.origin != "fitted":
            return "axes calibration"
        return ("this recording" if axes.pronation_axis_sd <= elbow_axes.PRONATION_AXIS_SD_MAX
                else FOREARM_AXIS_ASSUMED)

    @property
    def upper_arm_axis(self) -> str:
        """Where the upper arm's long axis in its sensor's frame came from: ``axes
        calibration`` (a humeral rotation recording's, :func:`calibrate_axes`),
        ``accelerations`` (this recording's, within the flexion plane:
        :mod:`armtrack.tracking.lever_arms`) or ``sensor x axis`` (assumed: a strap's tilt
        within the flexion plane then offsets elbow flexion by a constant, the upper arm's
        half of it)."""
        axes = self.elbow_axes
        if axes is not None and axes.plausible and axes.upper_arm_axis is not None:
            return "axes calibration"
        if self.upper_arm_lever is not None and self.upper_arm_lever.used != 0.0:
            return UPPER_ARM_AXIS_FROM_ACCELERATIONS
        return UPPER_ARM_AXIS_ASSUMED

    @property
    def gyro_bias_sizes(self) -> dict[str, float]:
        """deg/s, the size of each gyroscope bias taken off (:attr:`gyro_bias`): the same
        for a left arm as for its mirror image."""
        return {name: float(np.rad2deg(np.linalg.norm(bias)))
                for name, bias in self.gyro_bias.items()}

    @property
    def upper_arm_skin_twist(self) -> float:
        """rad per rad: the twist the upper-arm sensor's skin was found to miss per radian
        of its own axial twist, by which the upper arm was turned further (0: not found;
        :mod:`armtrack.tracking.elbow_axes`)."""
        return 0.0 if self.elbow_axes is None else float(self.elbow_axes.skin_twist)

    @property
    def shoulder_rhythm_fit(self) -> float:
        """The largest fraction of the shoulder's acceleration a stretch's rhythm explains
        (NaN unless the smoother ran)."""
        return max((f.rhythm.fit for f in self.shoulder_fits), default=float("nan"))

    @property
    def shoulder_path_why(self) -> str:
        """What set the smoother's shoulder path, in one line per gap-free stretch
        (:meth:`armtrack.tracking.shoulder.ShoulderFit.why`; empty unless it ran)."""
        if len(self.shoulder_fits) == 1:
            return self.shoulder_fits[0].why()
        return "\n".join(f"stretch {k + 1}: {fit.why()}"
                         for k, fit in enumerate(self.shoulder_fits))

    def sidecar(self) -> dict:
        """What a track table's JSON sidecar says of it: the arm and how it was tracked."""
        return {"GeneratedBy": [bids.generated_by_entry()],
                "TrackedArm": self.side, "Method": self.method, "Shoulder": self.shoulder,
                "SegmentFrames": self.alignment,
                **({"ElbowAxesRefused": self.alignment_refused}
                   if self.alignment_refused else {}),
                "ForearmAxis": self.forearm_axis,
                "UpperArmAxis": self.upper_arm_axis,
                **({"UpperArmAxisTurnDeg": round(float(np.rad2deg(self.upper_arm_lever.used)),
                                                 2)}
                   if self.upper_arm_axis == UPPER_ARM_AXIS_FROM_ACCELERATIONS else {}),
                "UpperArmSkinTwist": round(self.upper_arm_skin_twist, 4),
                **({"RelativeHeading": self.relative_headings[0].summary()}
                   if self.relative_headings else {}),
                **({"StartGyroBiasDegPerS": {name: round(size, 3) for name, size
                                             in self.gyro_bias_sizes.items()}}
                   if self.gyro_bias else {}),
                "RateTiming": self.rate_timing,
                "Increments": self.increments,
                "AnglesNote": "forearm_rotation and the ISB shoulder angles mean the same "
                              "movement on either side (a left arm's are those of its mirror "
                              "image, as Wu et al. 2005 recommend)"}

    @property
    def max_heading_correction(self) -> float:
        """rad, the largest heading correction applied."""
        finite = np.isfinite(self.heading_correction)
        return float(np.max(np.abs(self.heading_correction[finite]))) if finite.any() else 0.0


@dataclass
class TrackResult:
    """Tracked arm, one row per input sample.

    Attributes
    ----------
    time : ndarray (N,)
        s.
    wrist, elbow, shoulder : ndarray (N, 3)
        m, world axes, origin at the start shoulder.
    elbow_flexion, forearm_rotation : ndarray (N,)
        rad; the forearm's rotation has the right arm's sign on either side (a left arm's
        is its mirror image's), so a pronation has the same sign on both.
    shoulder_angles : ndarray (N, 3)
        ISB plane of elevation, elevation, axial rotation, rad; for a left arm those of its
        mirror image, as Wu et al. 2005 recommend, so they mean the same on both sides.
    upper_arm, forearm : ndarray (N, 4)
        Segment orientations, ``world_from_segment`` quaternions (a left arm's segment
        frames: x distal, z lateral, y posterior in the start pose; :mod:`armtrack.core.mirror`).
    interpolated : ndarray (N,) bool
        Rows whose IMU samples were interpolated over a short gap.
    info : TrackInfo
        Calibration and each stage's diagnostics.
    """

    time: np.ndarray
    wrist: np.ndarray
    elbow: np.ndarray
    shoulder: np.ndarray
    elbow_flexion: np.ndarray
    forearm_rotation: np.ndarray
    shoulder_angles: np.ndarray
    upper_arm: np.ndarray
    forearm: np.ndarray
    interpolated: np.ndarray
    info: TrackInfo

    @property
    def side(self) -> str:
        """The arm tracked, ``right`` or ``left``."""
        return self.info.side

    def range_of_motion(self) -> list:
        """Each joint angle's range of motion over the recording
        (:func:`armtrack.tracking.range_of_motion.arm_range_of_motion`): a list of
        :class:`~armtrack.tracking.range_of_motion.AngleRange`, rad."""
        return range_of_motion.arm_range_of_motion(self.elbow_flexion, self.forearm_rotation,
                                                   self.shoulder_angles)

    def repetitions(self, choice: str = "on") -> repetitions.Repetitions:
        """The recording's repetitions and each one's range of motion
        (:func:`armtrack.tracking.repetitions.arm_repetitions`), cut on the tracked wrist
        path and elbow angles; ``choice`` ``auto`` cuts only a recording of up to
        :data:`~armtrack.tracking.repetitions.MAX_SESSION_DURATION`, ``off`` none
        (:func:`~armtrack.tracking.repetitions.cut_by_default`; the empty result says
        why)."""
        fs = 1.0 / float(np.median(np.diff(self.time))) if len(self.time) > 1 else 1.0
        duration = float(self.time[-1] - self.time[0]) + 1.0 / fs if len(self.time) else 0.0
        if not repetitions.cut_by_default(duration, choice):
            return repetitions.Repetitions.not_cut(repetitions.not_cut_reason(choice))
        return repetitions.arm_repetitions(self.time, self.wrist, self.elbow_flexion,
                                           self.forearm_rotation, self.shoulder_angles, fs)

    def sidecar(self, cut: repetitions.Repetitions | None = None) -> dict:
        """The track table's JSON sidecar: :meth:`TrackInfo.sidecar`, the range of motion
        (``RangeOfMotion``, deg, :func:`~armtrack.tracking.range_of_motion.ranges_record`)
        and the repetitions' (``Repetitions``, :meth:`~armtrack.tracking.repetitions.
        Repetitions.record`; ``cut``, those of :meth:`repetitions` already cut, if
        any; by default those of ``repetitions("auto")``)."""
        cut = self.repetitions("auto") if cut is None else cut
        return {**self.info.sidecar(),
                "RangeOfMotion": range_of_motion.ranges_record(self.range_of_motion()),
                "Repetitions": cut.record()}

    def mirrored(self) -> TrackResult:
        """The result of the mirror-image arm (:mod:`armtrack.core.mirror`): positions and
        segment orientations mirrored, the heading correction's sense reversed, angles kept
        (they are defined on the right arm for either side)."""
        info = replace(self.info, heading_correction=-self.info.heading_correction)
        return replace(self, wrist=mirror.mirror_positions(self.wrist),
                       elbow=mirror.mirror_positions(self.elbow),
                       shoulder=mirror.mirror_positions(self.shoulder),
                       upper_arm=mirror.mirror_orientations(self.upper_arm),
                       forearm=mirror.mirror_orientations(self.forearm), info=info)

    def to_array(self) -> np.ndarray:
        """The ``armtrack track`` table as (N, 16) floats, columns :data:`TRACK_COLUMNS`.

        Positions in m, angles in deg, ``interpolated`` 0/1.
        """
        return np.column_stack(self.columns_in_order())

    def columns_in_order(self) -> list[np.ndarray]:
        """The columns of :meth:`to_array`, not side by side: (N,) or (N, 3) arrays, in
        order (for :func:`armtrack.io.tsv.write_side_by_side`)."""
        return [self.time, self.wrist, self.elbow, self.shoulder,
                np.rad2deg(self.elbow_flexion), np.rad2deg(self.forearm_rotation),
                np.rad2deg(self.shoulder_angles), self.interpolated.astype(float)]

    def to_frame(self) -> pd.DataFrame:
        """The ``armtrack track`` table as a DataFrame (see :meth:`to_array`)."""
        return pd.DataFrame(self.to_array(), columns=TRACK_COLUMNS)


def check_imu(recording: bids.Recording, points=SENSORS) -> dict[str, bids.TrackedPoint]:
    """Validate an IMU recording for tracking; returns the sensors' tracked points.

    The checks of :class:`armtrack.tracking.imu_checks.ImuChecks` on the whole recording.
    """
    checks = ImuChecks(points)
    found = checks.update(recording)
    checks.finish()
    return found


#: what orientation estimation is fed: ``rate`` the sampled rate of turn and specific force;
#: ``delta-q`` the rate that turns the sensor by the device's own DeltaQ over each period;
#: ``delta-qv`` that and the specific force from DeltaV
INCREMENT_SOURCES = ("rate", "delta-q", "delta-qv")
#: used when a recording carries the device's increments (measured: reports/benchmarks.md)
DEFAULT_WITH_INCREMENTS = "delta-q"


def increments_of(recording: bids.Recording, increments: str | None = None) -> str:
    """The increment source for a recording: as given (checked against what it carries),
    else :data:`DEFAULT_WITH_INCREMENTS` when every sensor has DeltaQ, else ``rate``."""
    source = recording.path or "recording"
    imus = [p for p in recording.points.values() if p.gyr is not None]
    has_q = bool(imus) and all(p.delta_q is not None for p in imus)
    has_v = bool(imus) and all(p.delta_v is not None for p in imus)
    if increments is None:
        return DEFAULT_WITH_INCREMENTS if has_q else "rate"
    if increments not in INCREMENT_SOURCES:
        raise ArmtrackError(source, f"unknown increment source {increments!r} "
                            f"(known: {', '.join(INCREMENT_SOURCES)})")
    if increments != "rate" and not has_q:
        raise ArmtrackError(source, "no DeltaQ channels (delta_q_w..z) for --increments "
                            f"{increments}")
    if increments == "delta-qv" and not has_v:
        raise ArmtrackError(source, "no DeltaV channels (delta_v_x..z) for --increments "
                            "delta-qv")
    return increments


def sensor_parts(point: bids.TrackedPoint, fs: float, increments: str = "rate"
                 ) -> list[np.ndarray]:
    """A sensor's specific force, rate (and field), ``[acc, gyr(, mag)]`` (N, 3) each, SI
    units, gaps still NaN: the recording's own arrays where nothing replaces them.

    ``increments`` (:data:`INCREMENT_SOURCES`) replaces the sampled rate by the rate of each
    DeltaQ over its period (and, for ``delta-qv``, the specific force by DeltaV x fs)."""
    gyr, acc = point.gyr, point.acc
    if increments != "rate":
        finite = np.all(np.isfinite(point.delta_q), axis=1)
        gyr = np.full((len(point.delta_q), 3), np.nan)
        gyr[finite] = orientation.rates_from_increments(point.delta_q[finite], fs)
        if increments == "delta-qv":
            acc = np.asarray(point.delta_v) * fs
    return [acc, gyr] + ([point.mag] if point.mag is not None else [])


def sensor_columns(point: bids.TrackedPoint, fs: float, increments: str = "rate"
                   ) -> np.ndarray:
    """:func:`sensor_parts` side by side, (N, 6) or (N, 9)."""
    return np.hstack(sensor_parts(point, fs, increments))


def sensor_arrays(point: bids.TrackedPoint, fs: float, source: str, increments: str = "rate"):
    """Gap-filled (acc, gyr, mag) of a sensor, (N, 3) each in SI units (mag None without a
    magnetometer), and its gap report (short NaN runs interpolated, long ones left NaN);
    see :func:`sensor_parts`.

    In C order, as offline VQF takes them.  Where a sensor has no gap they are copied once,
    or not at all where the recording's own are in C order (then made read-only): side by
    side, filled and made contiguous, they were copied three times (0.08 s and 0.16 GB of
    fresh memory on 1 h of two sensors at 100 Hz)."""
    parts, report = signals.fill_gaps_of(sensor_parts(point, fs, increments), fs,
                                         MAX_INTERPOLATED_GAP, source=f"{source} {point.name}")
    views = []
    for part in parts:
        view = part.view()
        view.flags.writeable = False
        views.append(view)
    acc, gyr, *mag = views
    return acc, gyr, (mag[0] if mag else None), report


def _sensor_table(points: dict, fs: float, source: str, increments: str):
    """Every sensor's :func:`sensor_arrays`: ``({name: (acc, gyr, mag)}, {name: report})``."""
    arrays, reports = {}, {}
    for name, point in points.items():
        acc, gyr, mag, reports[name] = sensor_arrays(point, fs, source, increments)
        arrays[name] = (acc, gyr, mag)
    return arrays, reports


def _rows_of(arrays: dict, rows: slice) -> dict:
    """The ``{name: (acc, gyr, mag)}`` arrays' ``rows`` (a missing magnetometer stays None)."""
    return {k: tuple(None if a is None else a[rows] for a in v) for k, v in arrays.items()}


def gap_free_stretches(reports: list, n: int, fs: float, source: str, *,
                       start: int | None = None, warn: bool = True) -> list[slice]:
    """The stretches (row slices) between the long gaps of any sensor's
    :class:`~armtrack.core.signals.GapReport`, over ``n`` rows at ``fs`` Hz.

    ``warn``: say how many long gaps split the recording.  ``start``: refuse
    (ArmtrackError naming ``source``) a first stretch that does not hold that many rows
    from row 0 (the static start window).
    """
    bad = np.zeros(n, dtype=bool)
    for report in reports:
        for s0, s1 in report.long_gaps:
            bad[int(round(s0 * fs)):int(round(s1 * fs))] = True
    stretches = [slice(a, b) for a, b in signals.nan_runs(~bad)]
    if warn and bad.any():
        warnings.warn(f"{source}: {len(signals.nan_runs(bad))} gap(s) longer than "
                      f"{MAX_INTERPOLATED_GAP} s split the recording; rows inside are NaN",
                      ArmtrackWarning, stacklevel=3)
    if start is not None and (not stretches or stretches[0].start != 0
                              or stretches[0].stop < start):
        raise ArmtrackError(source, "the static start window has missing samples")
    return stretches


def rate_timing_of(recording: bids.Recording, rate_timing: str | None = None,
                   increments: str = "rate") -> str:
    """How the recording's rates are timed: as given, else its sidecar's
    :data:`armtrack.io.bids.SAMPLE_TIMING_FIELD`, else ``interval`` (real sensors report
    the mean over the sample period ending at each row).  Rates from the device's own
    increments (``increments`` other than ``rate``) are integrals over the period ending at
    each row: ``interval`` whatever the rest says."""
    timing = rate_timing or recording.metadata.get(bids.SAMPLE_TIMING_FIELD) or "interval"
    if timing not in orientation.RATE_TIMINGS:
        raise ArmtrackError(recording.path or "recording", f"unknown rate timing {timing!r} "
                            f"(known: {', '.join(orientation.RATE_TIMINGS)})")
    return "interval" if increments != "rate" else timing


def start_gyro_biases(arrays: dict, fs: float) -> dict[str, np.ndarray]:
    """Each gyroscope's bias as the static start shows it: rad/s (3,), sensor frame.

    The mean rate over the first :data:`~armtrack.tracking.calibration.START_DURATION` s of
    ``{name: (acc, gyr, mag)}`` arrays ((N, 3) each), for each sensor whose start window
    is still (:func:`~armtrack.tracking.calibration.start_window`; one that is not is left
    out, and its bias is left to the orientation filter).  The protocol holds the arm still
    there, so the mean is the bias to within the noise (0.1 deg/s RMS on the realistic
    simulator with its postural sway, against 0.6 deg/s for offline VQF's own estimate
    there: VQF detects rest only below 2 deg/s of rate, bias included, and only after 1.5 s
    of it).
    """
    biases = {}
    for name, (acc, gyr, _) in arrays.items():
        window = calibration.start_window(gyr, acc, fs)
        if window.still:
            biases[name] = window.gyro_bias
    return biases


def orientations_of(method: str, arrays: dict, fs: float, rate_timing: str = "interval",
                    start: int = 1, reading: zhou2008.PaperReading | None = None,
                    worker=None, gyro_bias: dict | None = None) -> dict[str, np.ndarray]:
    """Each sensor's ``world_from_sensor`` quaternions (N, 4) as ``method`` estimates them,
    from ``{name: (acc, gyr, mag)}`` gap-free arrays; ``start`` samples of static start
    (the paper's strapdown integration starts there); ``worker``: an
    :class:`~armtrack.tracking.orientation_worker.OrientationWorker` for VQF;
    ``gyro_bias``: ``{name: (3,) rad/s}`` taken off each named sensor's rate before VQF
    (:func:`start_gyro_biases`)."""
    if method != "zhou2008":
        gyro_bias = gyro_bias or {}
        sensors = [(g if name not in gyro_bias else g - gyro_bias[name], a, m)
                   for name, (a, g, m) in arrays.items()]
        # instantaneous rates are fed at mid-step (armtrack); plain VQF takes them as they are
        quats = orientation.vqf_orientations(sensors, fs, midpoint=method == "armtrack"
                                             and rate_timing == "instant", worker=worker)
        return dict(zip(arrays, quats, strict=True))
    gyro_reading = (reading or zhou2008.PaperReading()).gyro
    return {name: zhou2008.paper_orientation(acc, gyr, mag, fs, start, gyro_reading)
            for name, (acc, gyr, mag) in arrays.items()}


def first_calibration(method: str, quats: dict, fs: float, start: int, source: str, *,
                      fit_axes: bool = True, lean: calibration.FlexionLean | None = None,
                      axes_prior: elbow_axes.ElbowAxes | None = None,
                      arrays: dict | None = None,
                      upper_arm_length: float | None = None) -> calibration.ArmCalibration:
    """The calibration from the first gap-free stretch's sensor quaternions (N, 4) each:
    the rolls, and for ``armtrack`` (``fit_axes``) the elbow's fitted axes over its first
    :data:`~armtrack.tracking.elbow_axes.FIT_DURATION` s (from ``axes_prior``, an axes
    calibration's, where given: then even where the elbow hardly flexes), with the upper
    arm's long axis from the accelerations where ``arrays`` gives the stretch's ``{name:
    (acc, gyr, mag)}`` from its first row and ``upper_arm_length`` (m) the length they are
    checked against (:mod:`armtrack.tracking.lever_arms`)."""
    calib = calibration.calibrate_rolls(quats["upper_arm"], quats["forearm"], start,
                                        functional=method != "zhou2008", source=source,
                                        lean=lean)
    if fit_axes and method == "armtrack" and (calib.roll_source == "flexion"
                                              or axes_prior is not None):
        rows = slice(0, int(round(elbow_axes.FIT_DURATION * fs)))
        signals = None
        if arrays is not None and upper_arm_length is not None:
            (acc_u, gyr_u, _), (acc_f, gyr_f, _) = arrays["upper_arm"], arrays["forearm"]
            signals = lever_arms.SensorSignals(acc_u[rows], acc_f[rows], gyr_u[rows],
                                               gyr_f[rows], upper_arm_length)
        calib = calibration.align_to_elbow_axes(calib, quats["upper_arm"][rows],
                                                quats["forearm"][rows], start, fs,
                                                prior=axes_prior, signals=signals)
    return calib


def axes_prior_of(axes_calibration: AxesCalibration | None, method: str, fit_axes: bool,
                  subject: str | None, side: str, source: str) -> elbow_axes.ElbowAxes | None:
    """The prior of the elbow's axes an axes calibration gives a recording (None without
    one), refusing (ArmtrackError naming ``source``) one that does not apply."""
    if axes_calibration is None:
        return None
    if method != "armtrack" or not fit_axes:
        raise ArmtrackError(source, "an axes calibration sets the segment frames of the "
                            "armtrack method (not with --method "
                            f"{method}{'' if fit_axes else ' or --segment-frames rolls'})")
    axes_calibration.check_applies(subject, side, source)
    return axes_calibration.prior()


def relative_heading_for(relative_heading: bool | None, six_d: bool, method: str) -> bool:
    """Whether the forearm's relative heading is looked for: as asked (``armtrack`` only),
    else where a sensor has no magnetometer (:mod:`armtrack.tracking.relative_heading`)."""
    return bool(six_d if relative_heading is None else relative_heading) and (
        method == "armtrack")


def with_relative_heading(quats: dict[str, np.ndarray], fs: float, start: int
                          ) -> tuple[dict[str, np.ndarray], RelativeHeading, np.ndarray | None]:
    """A stretch's sensor quaternions (N, 4) with the forearm turned onto the upper arm's
    heading where the elbow's constraint shows it (:mod:`armtrack.tracking.
    relative_heading`; ``start`` rows of static start), what was found, and the turn (rad,
    (N,); None where nothing was)."""
    found = forearm_heading(quats["upper_arm"], quats["forearm"], fs, start)
    if not found.anchored:
        return quats, found, None
    turn = found.angle()
    return {**quats, "forearm": turned_forearm(quats["forearm"], turn)}, found, turn


def hinge_for(hinge_correction: bool | None, six_d: bool, heading_found: bool) -> bool:
    """Whether a stretch gets the hinge constraint's heading correction: as asked, else
    where a sensor has no magnetometer and the forearm's relative heading was not found
    (:mod:`armtrack.tracking.relative_heading`, which follows the drift itself)."""
    if hinge_correction is not None:
        return hinge_correction
    return six_d and not heading_found


def hinge_axis_known(calib: calibration.ArmCalibration) -> bool:
    """Whether the flexion axis is known, so that the hinge constraint says something of
    the forearm's heading: found by flexion (the rolls) or set by the elbow's axes."""
    return calib.roll_source == "flexion" or calib.upper_arm_alignment is not None


def _track_segment(method, arrays, fs, start, calib, source, quats=None,
                   rate_timing: str = "interval", reading=None, hinge_correction=False,
                   fit_axes=True, axes_prior=None, upper_arm_length=None):
    """Orientations of one gap-free stretch: (sensor quats, segment quats, heading, calib;
    the calibration found here where ``calib`` is None, the upper arm's axis checked against
    ``upper_arm_length``, m, where given)."""
    if quats is None:
        quats = orientations_of(method, arrays, fs, rate_timing, start, reading,
                                gyro_bias=gyro_biases_of(method, arrays, fs))
    if calib is None:
        calib = first_calibration(method, quats, fs, start, source, fit_axes=fit_axes,
                                  axes_prior=axes_prior, arrays=arrays,
                                  upper_arm_length=upper_arm_length)
    upper, fore = calibration.segments(quats["upper_arm"], quats["forearm"], calib)
    heading = np.zeros(len(upper))
    # the hinge axis must be known for its constraint to say anything about heading
    if hinge_correction and method == "armtrack" and hinge_axis_known(calib):
        fore, heading = calibration.hinge_heading_correction(upper, fore, fs)
    return quats, upper, fore, heading, calib


def gyro_biases_of(method: str, arrays: dict, fs: float) -> dict[str, np.ndarray]:
    """The gyroscope biases ``method`` takes off before VQF: for ``armtrack`` those of the
    static start (:func:`start_gyro_biases` of ``{name: (acc, gyr, mag)}`` arrays that
    begin with it), none for plain VQF (the package as it is) or the paper's pipeline."""
    return start_gyro_biases(arrays, fs) if method == "armtrack" else {}


def _sensor_motion(mode, arrays, quats, fs, start):
    """The shoulder smoother's sensor-only inputs (None unless the shoulder is estimated)."""
    if mode != "estimate":
        return None
    (acc_u, gyr_u, _), (acc_f, gyr_f, _) = arrays["upper_arm"], arrays["forearm"]
    return shoulder.smoother_motion(quats["upper_arm"], quats["forearm"], acc_u, acc_f,
                                    gyr_u, gyr_f, fs, start)


def _shoulder_path(mode, arrays, quats, upper, fore, fs, start, lengths, lam, source, motion,
                   reading=None, origin=None):
    """The shoulder path (N, 3), m, once the segment orientations are known, the
    smoother's :class:`~armtrack.tracking.shoulder.ShoulderEstimate` and its
    :class:`~armtrack.tracking.shoulder.ShoulderFit` (None unless it ran)."""
    if mode == "fixed":
        return np.zeros((len(upper), 3)), None, None
    (acc_u, gyr_u, _), (acc_f, gyr_f, _) = arrays["upper_arm"], arrays["forearm"]
    arm = shoulder.ArmSignals(quats["upper_arm"], quats["forearm"], upper, fore, acc_u, acc_f,
                              gyr_u, gyr_f, fs, lengths[0], lengths[1], start)
    if mode == "lambda":
        return zhou2008.paper_shoulder(arm, lam.lam,
                                       (reading or zhou2008.PaperReading()).integral), None, None
    estimate = shoulder.estimate_shoulder(arm, source=source, motion=motion, origin=origin)
    return estimate.path, estimate, estimate.summary


def check_lengths(source: str, upper_arm_length: float, forearm_length: float) -> None:
    """Refuse (ArmtrackError naming ``source``) segment lengths that are not metres
    (:func:`armtrack.io.bids.check_segment_lengths`)."""
    if upper_arm_length is None or forearm_length is None:
        raise ArmtrackError(source, "segment lengths unknown")
    bids.check_segment_lengths(source, upper_arm_length, forearm_length)


def track(recording: bids.Recording, upper_arm_length: float, forearm_length: float,
          method: str = DEFAULT_METHOD, *, shoulder_mode: str | None = None,
          lambda_calibration: LambdaCalibration | None = None,
          rate_timing: str | None = None,
          paper_reading: zhou2008.PaperReading | None = None,
          increments: str | None = None, hinge_correction: bool | None = None,
          relative_heading: bool | None = None,
          fit_axes: bool = True, side: str | None = None,
          orientation_worker=None,
          axes_calibration: AxesCalibration | None = None) -> TrackResult:
    """Track the arm through a two-IMU recording.

    Parameters
    ----------
    recording : bids.Recording
        Tracked points ``upper_arm`` and ``forearm`` with ACCEL and GYRO (MAGN optional),
        starting with the static pose.
    upper_arm_length, forearm_length : float
        m.
    method : str
        One of :data:`METHODS`.
    shoulder_mode : {"estimate", "lambda", "fixed"}, optional
        Shoulder translation: armtrack's smoother (default of ``armtrack``), the paper's λ
        estimator (default of ``zhou2008``, needs ``lambda_calibration``) or held at its
        start (default of ``vqf``).
    lambda_calibration : LambdaCalibration, optional
        From :func:`calibrate_lambda`; checked against the recording's subject and rate.
    rate_timing : {"interval", "instant"}, optional
        ``interval``: a row's rates are the mean over the sample period ending at its time
        (real sensors' decimation filters); ``instant``: the rate at that time (an idealised
        simulator).  From the recording's sidecar (``SampleTiming``) when not given, else
        ``interval``.
    increments : {"rate", "delta-q", "delta-qv"}, optional
        Feed orientation estimation the sampled rate of turn, or the device's own
        increments where the recording carries them (Xsens DeltaQ / DeltaV channels; they are
        integrals over the sample period, so read as ``interval``).  Default: ``delta-q``
        when every sensor has DeltaQ, else ``rate``.
    hinge_correction : bool, optional
        ``armtrack`` only: remove a slowly varying heading error of the forearm by the hinge
        constraint; by default only where a sensor has no magnetometer and the forearm's
        relative heading was not found (module docstring).
    relative_heading : bool, optional
        ``armtrack`` only: bring the forearm's heading onto the upper arm's by the elbow's
        constraint, window by window (:mod:`armtrack.tracking.relative_heading`); by
        default only where a sensor has no magnetometer.
    fit_axes : bool
        ``armtrack`` only: set both segment frames by the elbow's flexion and pronation axes
        fitted to the motion (:mod:`armtrack.tracking.elbow_axes`); False keeps the sensor x
        axes as the bones, with the rolls only.
    paper_reading : zhou2008.PaperReading, optional
        How ``zhou2008`` reads the paper's gyroscope filter and double integrals (its
        module docstring); the chosen readings by default.  The paper itself gives wrist and
        elbow in the shoulder-originated frame where the shoulder is held still (reaching,
        rotation, designed paths): ``shoulder_mode="fixed"`` reproduces that protocol.
    side : {"right", "left"}, optional
        The arm; by default the one the recording's sidecar or participants.tsv names, else
        right with a warning (:func:`armtrack.io.arm_side.side_of`).  A left arm is tracked
        as its mirror image (:mod:`armtrack.core.mirror`) and the result mirrored back.
    orientation_worker : OrientationWorker, optional
        A second process for VQF (:mod:`armtrack.tracking.orientation_worker`): the same
        result, sooner on two cores.  The caller starts and closes it.
    axes_calibration : AxesCalibration, optional
        ``armtrack`` only: the elbow's axes from a calibration recording of the same subject,
        arm and mounting (:func:`calibrate_axes`), the prior of this recording's own fit
        (:func:`~armtrack.tracking.elbow_axes.calibrated_elbow_axes`).

    Returns
    -------
    TrackResult
    """
    arm, recording = _as_tracked(recording, side)
    source = str(recording.path or "recording")
    if method not in METHODS:
        raise ArmtrackError(None, f"unknown method {method!r} (known: {', '.join(METHODS)})")
    axes_prior = axes_prior_of(axes_calibration, method, fit_axes, recording.subject, arm,
                               source)
    check_lengths(source, upper_arm_length, forearm_length)
    fs = recording.sampling_frequency
    mode = shoulder_mode or DEFAULT_SHOULDER[method]
    if mode not in SHOULDER_MODES:
        raise ArmtrackError(None, f"unknown shoulder mode {mode!r} "
                            f"(known: {', '.join(SHOULDER_MODES)})")
    if mode == "lambda":
        if lambda_calibration is None:
            raise ArmtrackError(source, "the paper's shoulder estimator needs a λ calibration "
                                "(armtrack calibrate-lambda, then --lambda FILE) or "
                                "--shoulder fixed")
        lambda_calibration.check_applies(recording.subject, fs, source)
        if lambda_calibration.orientation_method != method:
            warnings.warn(f"{source}: λ was fitted with the {lambda_calibration.orientation_method}"
                          f" orientation pipeline, tracking uses {method}", ArmtrackWarning,
                          stacklevel=2)
        reading = paper_reading or zhou2008.PaperReading()
        fitted_with = zhou2008.PaperReading(lambda_calibration.gyro_reading,
                                            lambda_calibration.integral_reading)
        if fitted_with != reading:
            warnings.warn(f"{source}: λ was fitted with another reading of the paper "
                          f"({fitted_with}) than tracking uses ({reading})", ArmtrackWarning,
                          stacklevel=2)
    feed = increments_of(recording, increments)
    timing = rate_timing_of(recording, rate_timing, feed)
    points = check_imu(recording)
    six_d = any(point.mag is None for point in points.values())
    relative_heading = relative_heading_for(relative_heading, six_d, method)
    arrays, reports = _sensor_table(points, fs, source, feed)
    n = recording.n_samples
    start = int(round(calibration.START_DURATION * fs))
    segments = gap_free_stretches(list(reports.values()), n, fs, source, start=start)
    # the static start's bias, taken off every stretch (later ones have no rest of their own)
    gyro_bias = gyro_biases_of(method, arrays, fs)

    # each stretch's arrays, put at their rows once all are tracked (_stitched)
    upper, fore, heading, shoulder_path, shoulder_weight, shoulder_rest = ([] for _ in range(6))
    calib = origin = thorax = None
    fits, headings = [], []
    angles = kinematics.JointAngles.missing(n)
    # a second thread overlaps independent stages (numpy frees the GIL in its loops): the
    # shoulder smoother's sensor inputs with the segment frames, the joint angles with the
    # shoulder path; the same arithmetic as one after the other
    with ThreadPoolExecutor(max_workers=1) as beside:
        for seg in segments:
            part = _rows_of(arrays, seg)
            first = calib is None
            # later stretches have no static start: nothing pins their shoulder
            shoulder_start = start if first else 0
            quats = orientations_of(method, part, fs, timing, start if first else 1,
                                    paper_reading, orientation_worker, gyro_bias)
            turn = None
            if relative_heading:
                quats, found, turn = with_relative_heading(quats, fs, start if first else 1)
                headings.append(found)
            motion = beside.submit(_sensor_motion, mode, part, quats, fs, shoulder_start)
            _, u, f, h, calib = _track_segment(
                method, part, fs, start if first else 1, calib, source, quats,
                hinge_correction=hinge_for(hinge_correction, six_d, turn is not None),
                fit_axes=fit_axes, axes_prior=axes_prior, upper_arm_length=upper_arm_length)
            if turn is not None:
                h = h + turn
            motion = motion.result()
            upper.append((seg, u))
            fore.append((seg, f))
            heading.append((seg, h))
            if first:  # the first stretch holds the static start (gap_free_stretches)
                thorax = kinematics.thorax_frame(u[:start])
                # the shoulder rhythm's reference: the static start
                origin = shoulder.rhythm_origin(u, shoulder_start)
            segment_angles = beside.submit(kinematics.JointAngles.of, u, f, thorax)
            path, estimate, fit = _shoulder_path(
                mode, part, quats, u, f, fs, shoulder_start,
                (upper_arm_length, forearm_length), lambda_calibration, source, motion,
                paper_reading, origin)
            shoulder_path.append((seg, path))
            angles.put(seg, segment_angles.result())
            if fit is not None:
                fits.append(fit)
            if estimate is not None:
                shoulder_weight.append((seg, estimate.weight))
                shoulder_rest.append((seg, estimate.rest))
    upper, fore = _stitched(upper, n, (4,)), _stitched(fore, n, (4,))
    warn_if_ambiguous(headings, source)
    heading, shoulder_path = _stitched(heading, n), _stitched(shoulder_path, n, (3,))
    shoulder_weight = _stitched(shoulder_weight, n)
    shoulder_rest = _stitched(shoulder_rest, n, fill=False, dtype=bool)
    elbow, wrist = kinematics.joint_positions(upper, fore, upper_arm_length, forearm_length,
                                              shoulder_path)
    interpolated = np.zeros(n, dtype=bool)
    for report in reports.values():
        interpolated |= report.filled
    result = TrackResult(
        time=recording.time, wrist=wrist, elbow=elbow, shoulder=shoulder_path,
        elbow_flexion=angles.elbow_flexion, forearm_rotation=angles.forearm_rotation,
        shoulder_angles=angles.shoulder,
        upper_arm=upper, forearm=fore, interpolated=interpolated,
        info=TrackInfo(method=method, shoulder=mode, upper_arm_roll=float(calib.upper_arm_roll),
                       forearm_roll=float(calib.forearm_roll), roll_source=calib.roll_source,
                       start_samples=start, heading_correction=heading,
                       shoulder_weight=shoulder_weight, shoulder_rest=shoulder_rest,
                       shoulder_fits=fits,
                       long_gaps_s=[g for r in reports.values() for g in r.long_gaps],
                       rate_timing=timing, increments=feed, elbow_axes=calib.axes,
                       upper_arm_lever=calib.upper_arm_lever,
                       side=arm, relative_headings=headings, gyro_bias=gyro_bias),
    )
    return result.mirrored() if arm == "left" else result


def _stitched(parts: list[tuple[slice, np.ndarray]], n: int, shape: tuple = (), *,
              fill=np.nan, dtype=float) -> np.ndarray:
    """An (n, *shape) array of the gap-free stretches' arrays ``(rows, values)`` at their
    rows, ``fill`` elsewhere; a stretch's own array where it covers all n rows (not
    copied: a fresh (n, 4) array is 11.5 MB of new pages an hour at 100 Hz)."""
    if len(parts) == 1 and parts[0][0] == slice(0, n):
        return parts[0][1]
    out = np.full((n, *shape), fill, dtype=dtype)
    for rows, values in parts:
        out[rows] = values
    return out


def calibrate_axes(recording: bids.Recording, *, side: str | None = None,
                   rate_timing: str | None = None,
                   increments: str | None = None,
                   humeral_rotation: bids.Recording | None = None) -> AxesCalibration:
    """The elbow's axes of a calibration recording (the forearm rotated, the elbow
    flexed), for the recordings made after it with the same mounting
    (:mod:`armtrack.tracking.axes_calibration`).

    The axes are fitted as :func:`track` fits them (``armtrack``, the first gap-free
    stretch's first :data:`~armtrack.tracking.elbow_axes.FIT_DURATION` s; without a
    magnetometer, on the forearm turned onto the upper arm's heading).  Refused
    (ArmtrackError naming the recording) where the elbow never flexes, where the forearm's
    long axis stays undetermined (standard error above
    :data:`~armtrack.tracking.elbow_axes.PRONATION_AXIS_SD_MAX`: the forearm hardly
    rotates), or where the fit fails its checks (:func:`~armtrack.tracking.elbow_axes.
    fit_holds`).

    Parameters
    ----------
    recording : bids.Recording
        ``upper_arm`` and ``forearm`` sensors, starting with the static pose.
    side, rate_timing, increments : str, optional
        As :func:`track` takes them.
    humeral_rotation : bids.Recording, optional
        The shoulder's internal/external rotation test with the same straps (upper arm at
        the side, elbow at 90 deg, the forearm swung in and out): the calibration then
        carries the upper arm's long axis too (:func:`upper_arm_axis_of`).
    """
    arm, recording = _as_tracked(recording, side)
    source = str(recording.path or "recording")
    fs = recording.sampling_frequency
    feed = increments_of(recording, increments)
    timing = rate_timing_of(recording, rate_timing, feed)
    points = check_imu(recording)
    arrays, reports = _sensor_table(points, fs, source, feed)
    start = int(round(calibration.START_DURATION * fs))
    first = gap_free_stretches(list(reports.values()), recording.n_samples, fs, source,
                               start=start)[0]
    part = _rows_of(arrays, first)
    quats = orientations_of("armtrack", part, fs, timing, start,
                            gyro_bias=gyro_biases_of("armtrack", part, fs))
    six_d = any(point.mag is None for point in points.values())
    if relative_heading_for(None, six_d, "armtrack"):  # as track() turns it
        quats, _, _ = with_relative_heading(quats, fs, start)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmtrackWarning)  # said below, in its own words
        calib = first_calibration("armtrack", quats, fs, start, source)
    axes = calib.axes
    if axes is None:
        raise ArmtrackError(source, "the elbow never flexes by "
                            f"{np.rad2deg(calibration.MIN_FLEXION_FOR_ROLL):.0f} deg: no axes "
                            "calibration (flex the elbow and rotate the forearm)")
    if not axes.pronation_axis_sd <= elbow_axes.PRONATION_AXIS_SD_MAX:
        raise ArmtrackError(source, "the forearm hardly rotates here: its long axis is known "
                            f"to {np.rad2deg(axes.pronation_axis_sd):.1f} deg only (at most "
                            f"{np.rad2deg(elbow_axes.PRONATION_AXIS_SD_MAX):.1f}); no axes "
                            "calibration (rotate the forearm a few times, elbow flexed)")
    if not elbow_axes.fit_holds(axes):
        raise ArmtrackError(source, "the elbow's axes fitted here fail their checks "
                            f"(moved {np.rad2deg(axes.flexion_change):.1f} and "
                            f"{np.rad2deg(axes.pronation_change):.1f} deg, halves "
                            f"{axes.halves_apart:.1f} S.D. apart, heading "
                            f"{np.rad2deg(axes.heading):.1f} deg): no axes calibration")
    calibrated = AxesCalibration.of(axes, side=arm, subject=recording.subject, source=source,
                                    sampling_frequency=fs)
    if humeral_rotation is None:
        return calibrated
    if recording.subject and humeral_rotation.subject and \
            humeral_rotation.subject != recording.subject:
        raise ArmtrackError(humeral_rotation.path or "humeral rotation recording",
                            f"is of sub-{humeral_rotation.subject}, the axes calibration of "
                            f"sub-{recording.subject}")
    found = upper_arm_axis_of(humeral_rotation, side=arm, increments=increments)
    return calibrated.with_upper_arm_axis(found, str(humeral_rotation.path or "recording"))


def _as_tracked(recording: bids.Recording, side: str | None
                ) -> tuple[str, bids.Recording]:
    """The arm (:func:`~armtrack.io.arm_side.side_of`) and the recording as it is tracked:
    a left arm's mirrored into a right arm's."""
    arm = arm_side.side_of(recording, side)
    return arm, (arm_side.mirror_recording(recording) if arm == "left" else recording)


def upper_arm_axis_of(recording: bids.Recording, *, side: str | None = None,
                      increments: str | None = None, checked: bool = True) -> UpperArmAxis:
    """The upper arm's long axis (upper-arm sensor frame, a left arm's mirrored as tracked)
    in a humeral rotation recording (:mod:`armtrack.tracking.upper_arm_axis`); refused
    (ArmtrackError naming the recording) where the recording is of the other arm, and, if
    ``checked``, where the humerus does not turn about one axis near the sensor's x axis
    (unchecked, :meth:`UpperArmAxis.refusal` says so)."""
    if side is not None and (named := arm_side.named_side(recording)) not in (None, side):
        raise ArmtrackError(recording.path or "recording",
                            f"is of a {named} arm, the axes calibration of a {side} arm")
    _, recording = _as_tracked(recording, side)
    source = str(recording.path or "recording")
    fs = recording.sampling_frequency
    feed = increments_of(recording, increments)
    point = check_imu(recording)["upper_arm"]
    _, gyr, _, _ = sensor_arrays(point, fs, source, feed)
    found = humeral_rotation_axis(gyr, fs, int(round(calibration.START_DURATION * fs)))
    reason = found.refusal() if checked else None
    if reason:
        raise ArmtrackError(source, f"{reason}; no upper-arm axis")
    return found


def segment_lengths(motion_tsv: Path, upper_arm_length: float | None,
                    forearm_length: float | None) -> tuple[float, float]:
    """Lengths given on the command line, else from the dataset's ``participants.tsv``."""
    if not Path(motion_tsv).exists():  # a mistyped path is not a question of lengths
        raise ArmtrackError(motion_tsv, "file not found")
    if upper_arm_length is not None and forearm_length is not None:
        return upper_arm_length, forearm_length
    subject = bids.parse_entities(motion_tsv).get("sub")
    root = bids.dataset_root(motion_tsv)
    participants_file = root / "participants.tsv"
    if subject is None or not participants_file.exists():
        raise ArmtrackError(motion_tsv, "segment lengths unknown: give --upper-arm-length and "
                            "--forearm-length, or put them in the dataset's participants.tsv")
    table = bids.read_participants(root)
    if subject not in table.index:
        raise ArmtrackError(participants_file, f"no row for sub-{subject}")
    values = []
    for column, given in (("upper_arm_length", upper_arm_length),
                          ("forearm_length", forearm_length)):
        if given is not None:
            values.append(given)
            continue
        if column not in table.columns or not np.isfinite(table.loc[subject, column]):
            raise ArmtrackError(participants_file, f"no {column} for sub-{subject}")
        values.append(float(table.loc[subject, column]))
    return values[0], values[1]


def lambda_regression(recording: bids.Recording, upper_arm_length: float,
                      forearm_length: float, *, degree: int = 3, method: str = "zhou2008",
                      paper_reading: zhou2008.PaperReading | None = None) -> zhou2008.LambdaFit:
    """The regression of eq. (9) on a recording, without vetting it (see
    :func:`calibrate_lambda`): λ, its residuals and the derivatives it was fitted to."""
    source = str(recording.path or "recording")
    fs = recording.sampling_frequency
    points = check_imu(recording)
    feed = increments_of(recording)
    arrays = {}
    for name, point in points.items():
        acc, gyr, mag, _ = sensor_arrays(point, fs, source, feed)
        arrays[name] = (acc, gyr, mag)
    start = int(round(calibration.START_DURATION * fs))
    timing = rate_timing_of(recording, increments=feed)
    quats, upper, fore, _, _ = _track_segment(method, arrays, fs, start, None, source,
                                              rate_timing=timing, reading=paper_reading)
    (acc_u, gyr_u, _), (acc_f, gyr_f, _) = arrays["upper_arm"], arrays["forearm"]
    arm = shoulder.ArmSignals(quats["upper_arm"], quats["forearm"], upper, fore, acc_u, acc_f,
                              gyr_u, gyr_f, fs, upper_arm_length, forearm_length, start)
    terms = zhou2008.paper_terms(arm, (paper_reading or zhou2008.PaperReading()).integral)
    return zhou2008.fit_lambda(terms.sa_without_shoulder, terms.sb, fs, degree)


def calibrate_lambda(recording: bids.Recording, upper_arm_length: float, forearm_length: float,
                     *, degree: int = 3, min_repetitions: int = zhou2008.MIN_REPETITIONS,
                     method: str = "zhou2008",
                     paper_reading: zhou2008.PaperReading | None = None) -> LambdaCalibration:
    """Fit the paper's λ on a calibration recording (shoulder still, ~20 repetitions).

    ``method`` is the orientation pipeline whose free accelerations and segment angles make
    ``Sa`` and ``Sb`` (the paper's own by default); use the same one when tracking with it.

    The recording is refused (ArmtrackError) when it has fewer than ``min_repetitions``
    elbow movements, or when armtrack's own shoulder estimate moves by more than
    ``MAX_CALIBRATION_SHOULDER_MOTION`` RMS.
    """
    source = str(recording.path or "recording")
    ours = track(recording, upper_arm_length, forearm_length, "armtrack")
    displacement = np.linalg.norm(ours.shoulder, axis=1)
    # the RMS, not the peak: the estimate makes brief excursions where the shoulder is still
    moved = float(np.sqrt(np.nanmean(displacement**2)))
    if moved > zhou2008.MAX_CALIBRATION_SHOULDER_MOTION:
        raise ArmtrackError(source, f"the shoulder moved ({100 * moved:.1f} cm RMS, up to "
                            f"{100 * float(np.nanmax(displacement)):.1f} cm); a λ calibration "
                            "needs it held still")
    reps = zhou2008.count_repetitions(ours.elbow_flexion, recording.sampling_frequency)
    if reps == 0:
        raise ArmtrackError(source, "no movement found: a λ calibration needs ~20 repetitions "
                            "of elbow/shoulder movement with the shoulder held still")
    if reps < min_repetitions:
        raise ArmtrackError(source, f"only {reps} repetitions found; a λ calibration needs at "
                            f"least {min_repetitions} (the paper used about 20)")
    reading = paper_reading or zhou2008.PaperReading()
    fit = lambda_regression(recording, upper_arm_length, forearm_length, degree=degree,
                            method=method, paper_reading=reading)
    return LambdaCalibration(
        lam=[float(v) for v in fit.lam], degree=degree,
        residual_rms=[float(v) for v in fit.residual_rms], source=str(recording.path or ""),
        subject=recording.subject, sampling_frequency=recording.sampling_frequency,
        repetitions=reps, upper_arm_length=upper_arm_length, forearm_length=forearm_length,
        orientation_method=method, gyro_reading=reading.gyro,
        integral_reading=reading.integral)
