"""Calibration from the static start pose and from the elbow's kinematic constraint.

The start pose (every recording begins so): >= 2 s still, arm hanging straight down,
forearm neutral.  There the
two segment frames coincide, so the sensors' relative orientation is their relative roll.
The upper-arm sensor's own roll (where "anterior" is) is not visible while the arm hangs
vertically; it is found from elbow flexion: flexion swings the forearm towards the upper
arm's +y (anterior) axis.  The elbow is a hinge about the upper arm's z axis, so the forearm
axis stays perpendicular to it; a heading error between the two sensors' estimates breaks
that, which is how :func:`hinge_heading_correction` finds and removes it.

The rolls take each sensor's x axis as its bone.  A strap leaves it a few degrees off; where
the motion shows the elbow's flexion and pronation axes well enough
(:mod:`armtrack.tracking.elbow_axes`), :func:`align_to_elbow_axes` sets both segment frames
from them (and removes a constant heading error of the forearm found with them).  The upper
arm's long axis within the flexion plane, which the elbow's motion does not show, is turned
as the accelerations show it where the upper arm swings about the shoulder
(:mod:`armtrack.tracking.lever_arms`), about the fitted flexion axis or the rolls'.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from armtrack.core.errors import ArmtrackWarning
from armtrack.core.geometry import circular_mean
from armtrack.core.rotations import (
    axial_twist,
    axis_turn,
    from_rotation,
    quat_axis,
    quat_conjugate,
    quat_multiply,
    quat_rotate,
    twist_angle,
)
from armtrack.tracking import elbow_axes, lever_arms
from armtrack.tracking.kinematics import (
    X_AXIS,
    roll_quaternion,
    segment_axis,
    segment_orientation,
)

START_DURATION = 2.0  # s
STILL_GYRO_LIMIT = np.deg2rad(10.0)  # rad/s, RMS of the rate about its mean in the window
STILL_ACC_LIMIT = 0.5  # m/s^2, S.D. of |acc| in the window
MIN_FLEXION_FOR_ROLL = np.deg2rad(20.0)
#: ridge term of the heading fit: where the constraint says little (B^2 well below this,
#: a straight or vertical forearm) the correction shrinks to zero instead of chasing noise
HINGE_PRIOR = 0.05
#: s, S.D. of the heading correction's Gaussian window
HINGE_SMOOTHING = 4.0


@dataclass
class StartWindow:
    """The static start window of one sensor.

    Attributes
    ----------
    samples : int
        Rows in the window.
    gyro_bias : ndarray (3,)
        Mean rate in the window, rad/s.
    gyro_motion : float
        RMS of the rate about its mean, rad/s.
    acc_spread : float
        S.D. of the specific-force magnitude, m/s^2.
    still : bool
        Whether the window passes the stillness limits.
    specific_force : ndarray (3,)
        Mean specific force in the window, m/s^2, sensor frame: at rest, the upward
        vertical times g.
    """

    samples: int
    gyro_bias: np.ndarray
    gyro_motion: float
    acc_spread: float
    still: bool
    specific_force: np.ndarray

    @property
    def x_axis_from_down(self) -> float:
        """rad: the angle between the sensor's x axis and the downward vertical in the
        window (0 for a sensor whose x axis runs along a hanging bone to the hand; NaN
        without a finite specific force)."""
        size = float(np.linalg.norm(self.specific_force))
        if not size > 0:
            return float("nan")
        return float(np.arccos(np.clip(-self.specific_force[0] / size, -1.0, 1.0)))


def start_window_rows(fs: float, duration: float = START_DURATION) -> int:
    """Rows of the start window (its first ``duration`` s, at least 2) at ``fs`` Hz."""
    return max(2, int(round(duration * fs)))


def start_window(gyr: np.ndarray, acc: np.ndarray, fs: float,
                 duration: float = START_DURATION) -> StartWindow:
    """Measure the start window (first ``duration`` s) of one sensor (arrays (N, 3)); a
    window without a finite sample measures NaN and is not still."""
    n = start_window_rows(fs, duration)
    g, a = gyr[:n], acc[:n]
    with warnings.catch_warnings():  # numpy's "Mean of empty slice": the NaN says it
        warnings.simplefilter("ignore", RuntimeWarning)
        bias = np.nanmean(g, axis=0)
        motion = float(np.sqrt(np.nanmean(np.sum((g - bias) ** 2, axis=1))))
        spread = float(np.nanstd(np.linalg.norm(a, axis=1)))
        gravity = np.nanmean(a, axis=0)
    still = motion < STILL_GYRO_LIMIT and spread < STILL_ACC_LIMIT
    return StartWindow(n, bias, motion, spread, still, gravity)


def _mean_twist(quat: np.ndarray) -> float:
    return circular_mean(twist_angle(quat, X_AXIS))


def relative_roll(upper_arm_sensor: np.ndarray, forearm_sensor: np.ndarray) -> float:
    """``roll_forearm - roll_upper_arm`` (rad) from sensor quaternions (M, 4) in the start pose."""
    relative = quat_multiply(quat_conjugate(upper_arm_sensor), forearm_sensor)
    return _mean_twist(relative)


@dataclass
class FlexionLean:
    """The flexed samples' lean of the forearm axis in the upper-arm sensor's frame, summed
    (so that windows of a long recording add up to the whole recording's).

    Attributes
    ----------
    lean : ndarray (2,)
        Sum of the forearm axis' y and z components (upper-arm sensor frame) over the
        samples flexed by at least ``MIN_FLEXION_FOR_ROLL``.
    samples : int
        How many samples that is.
    """

    lean: np.ndarray
    samples: int

    @classmethod
    def of(cls, upper_arm_sensor: np.ndarray, forearm_sensor: np.ndarray) -> FlexionLean:
        """From sensor quaternions (N, 4) on a shared heading."""
        forearm_axis = segment_axis(forearm_sensor)
        in_upper = quat_rotate(quat_conjugate(upper_arm_sensor), forearm_axis)
        flexed = in_upper[:, 0] < np.cos(MIN_FLEXION_FOR_ROLL)
        return cls(in_upper[flexed, 1:].sum(axis=0), int(flexed.sum()))

    def __add__(self, other: FlexionLean) -> FlexionLean:
        return FlexionLean(self.lean + other.lean, self.samples + other.samples)

    @property
    def roll(self) -> float | None:
        """rad, the upper-arm sensor's roll; None with fewer than 5 flexed samples."""
        if self.samples < 5:
            return None
        return float(np.arctan2(-self.lean[1], self.lean[0]))


def flexion_roll(upper_arm_sensor: np.ndarray, forearm_sensor: np.ndarray) -> float | None:
    """Roll of the upper-arm sensor about its segment (rad), from elbow flexion.

    In the upper-arm sensor's frame the forearm axis leans towards the segment's +y axis,
    which is ``(0, cos roll, -sin roll)``; the flexed samples' mean lean gives the roll.
    Returns None when the elbow never flexes by ``MIN_FLEXION_FOR_ROLL``.
    """
    return FlexionLean.of(upper_arm_sensor, forearm_sensor).roll


def smooth_slowly(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing (S.D. ``sigma`` samples) of a slowly varying signal (N,).

    Block means over ``sigma / 8`` samples are smoothed and interpolated back: the same
    result to well under a percent for sigma of hundreds of samples, at a small fraction of
    the cost of a long direct kernel.
    """
    block = max(1, int(sigma // 8))
    n = len(x)
    if block == 1:
        return gaussian_filter1d(x, sigma, mode="nearest", truncate=4.0)
    pad = (-n) % block
    means = np.concatenate([x, np.full(pad, x[-1])]).reshape(-1, block).mean(axis=1)
    smooth = gaussian_filter1d(means, sigma / block, mode="nearest", truncate=4.0)
    centres = np.arange(len(means)) * block + 0.5 * (block - 1)
    return np.interp(np.arange(n), centres, smooth)


def hinge_heading_correction(upper_arm_segment: np.ndarray, forearm_segment: np.ndarray,
                             fs: float, *, smoothing: float = HINGE_SMOOTHING,
                             iterations: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Remove a slowly varying heading error of the forearm relative to the upper arm.

    For a hinge elbow the forearm axis ``x_fa`` is perpendicular to the upper arm's flexion
    axis ``z_ua``.  A heading error ``d`` (rotation about the world vertical) of the forearm
    estimate turns ``x_fa`` and makes ``c = z_ua . Rz(d) x_fa`` non-zero; to first order
    ``c = A + B d`` with ``A = z_ua . x_fa`` and ``B = z_ua . (e_z x x_fa)``.  ``d(t)`` is the
    Gaussian-windowed ridge solution ``-sum(A B) / (sum(B^2) + HINGE_PRIOR)``, iterated;
    samples where the heading is unobservable (``B`` near 0, a vertical forearm) carry no
    weight and the correction shrinks to zero where none carry weight.

    Parameters
    ----------
    upper_arm_segment, forearm_segment : ndarray (N, 4)
        ``world_from_segment`` quaternions.
    fs : float
        Hz.
    smoothing : float
        S.D. of the Gaussian window, s (the error is assumed to change slower than that).
    iterations : int
        Linearisation passes.

    Returns
    -------
    corrected : ndarray (N, 4)
        Forearm segment quaternions with the heading error removed.
    heading : ndarray (N,)
        The heading correction applied (about the world z axis), rad: minus the error.
    """
    z_ua = quat_axis(upper_arm_segment, 2)
    x_fa = segment_axis(forearm_segment)
    heading = np.zeros(len(z_ua))
    sigma = smoothing * fs
    for _ in range(iterations):
        c, s = np.cos(heading), np.sin(heading)
        x = c * x_fa[:, 0] - s * x_fa[:, 1]  # x_fa turned about the vertical by `heading`
        y = s * x_fa[:, 0] + c * x_fa[:, 1]
        a = z_ua[:, 0] * x + z_ua[:, 1] * y + z_ua[:, 2] * x_fa[:, 2]
        # z_ua . (e_z x x_fa) with e_z x x_fa = (-y, x, 0)
        b = z_ua[:, 1] * x - z_ua[:, 0] * y
        num = smooth_slowly(a * b, sigma)
        den = smooth_slowly(b * b, sigma)
        heading = heading - num / (den + HINGE_PRIOR)
    return quat_multiply(heading_turn(heading), forearm_segment), heading


@dataclass
class ArmCalibration:
    """Sensor-to-segment rolls and what they were found from.

    Attributes
    ----------
    upper_arm_roll, forearm_roll : float
        rad; ``world_from_sensor = world_from_segment Rx(roll)``.
    roll_source : str
        ``"flexion"`` (functional) or ``"assumed"`` (0: sensor z taken as lateral).
    upper_arm_alignment, forearm_alignment : ndarray (4,), optional
        ``sensor_from_segment`` quaternions from the elbow's fitted axes
        (:func:`align_to_elbow_axes`); the rolls alone (sensor x along the bone) otherwise.
    axes : ElbowAxes, optional
        The fitted axes.
    forearm_heading : float
        rad, turn of the forearm's orientation about the vertical (world z) that removes
        the constant heading error the axes' fit found (0 without one).
    upper_arm_skin_twist : float
        rad per rad, the twist the upper-arm sensor's skin misses per radian of its own
        axial twist (:attr:`~armtrack.tracking.elbow_axes.ElbowAxes.skin_twist`); the upper
        arm is turned about its long axis by that much more (0: not at all).
    twist_reference : ndarray (4,), optional
        The upper-arm sensor's ``world_from_sensor`` at the start, from which its axial
        twist is measured (:func:`~armtrack.core.rotations.axial_twist`).
    upper_arm_lever : InPlaneAxis, optional
        The upper arm's long axis within the flexion plane as the accelerations gave it
        (:mod:`armtrack.tracking.lever_arms`; None where they were not asked), which set the
        upper arm's frame where its turn is not 0 and no axes calibration gave the axis.
    """

    upper_arm_roll: float
    forearm_roll: float
    roll_source: str
    upper_arm_alignment: np.ndarray | None = None
    forearm_alignment: np.ndarray | None = None
    axes: elbow_axes.ElbowAxes | None = None
    forearm_heading: float = 0.0
    upper_arm_skin_twist: float = 0.0
    twist_reference: np.ndarray | None = None
    upper_arm_lever: lever_arms.InPlaneAxis | None = None


def calibrate_rolls(upper_arm_sensor: np.ndarray, forearm_sensor: np.ndarray, start: int,
                    *, functional: bool = True, source: str = "recording",
                    lean: FlexionLean | None = None) -> ArmCalibration:
    """Rolls of both sensors from the start pose and (if ``functional``) elbow flexion.

    Parameters
    ----------
    upper_arm_sensor, forearm_sensor : ndarray (N, 4)
        Sensor-to-world quaternions on a shared heading.
    start : int
        Samples in the static start window.
    functional : bool
        Find the upper-arm roll from flexion; otherwise assume 0.
    source : str
        Named in warnings.
    lean : FlexionLean, optional
        The flexion lean of the whole recording when the quaternions are only its start
        (a long recording tracked in windows).
    """
    rel = relative_roll(upper_arm_sensor[:start], forearm_sensor[:start])
    roll = None
    if functional:
        roll = (lean or FlexionLean.of(upper_arm_sensor, forearm_sensor)).roll
    how = "flexion"
    if roll is None:
        if functional:
            warnings.warn(f"{source}: the elbow never flexes by "
                          f"{np.rad2deg(MIN_FLEXION_FOR_ROLL):.0f} deg; sensor roll assumed 0 "
                          "(sensor z lateral), shoulder plane/axial angles uncertain",
                          ArmtrackWarning, stacklevel=2)
        roll, how = 0.0, "assumed"
    return ArmCalibration(upper_arm_roll=roll, forearm_roll=roll + rel, roll_source=how)


def align_to_elbow_axes(calibration: ArmCalibration, upper_arm_sensor: np.ndarray,
                        forearm_sensor: np.ndarray, start: int, fs: float,
                        prior: elbow_axes.ElbowAxes | None = None,
                        signals: lever_arms.SensorSignals | None = None) -> ArmCalibration:
    """The calibration with both segment frames set by the elbow's fitted axes, where the
    fit is plausible (:func:`~armtrack.tracking.elbow_axes.checked_elbow_axes`), else by the
    flexion axis of its fit with the skin's lag where there is one
    (:attr:`~armtrack.tracking.elbow_axes.ElbowAxes.lag_flexion_axis`: the forearm's long
    axis then its sensor's x axis, the heading not turned), else by the rolls alone; a
    rejected fit is kept in ``axes``.

    Parameters
    ----------
    calibration : ArmCalibration
        The rolls (they give the assumed axes the fit starts from and is held to).
    upper_arm_sensor, forearm_sensor : ndarray (N, 4)
        ``world_from_sensor`` quaternions on a shared heading: the first
        :data:`~armtrack.tracking.elbow_axes.FIT_DURATION` s of the recording's first
        gap-free stretch, starting with the static start.
    start : int
        Samples in the static start window.
    fs : float
        Hz.
    prior : ElbowAxes, optional
        An axes calibration of the same mounting (:mod:`armtrack.tracking.axes_calibration`):
        the axes are then :func:`~armtrack.tracking.elbow_axes.calibrated_elbow_axes`, always
        used, and the upper arm's long axis the calibration's where it found one
        (:mod:`armtrack.tracking.upper_arm_axis`), else the sensor's x axis.
    signals : SensorSignals, optional
        The same rows' specific forces and rates: the sensors' levers are then fitted to
        them (:func:`~armtrack.tracking.lever_arms.fit_sensor_levers`, the forearm on the
        upper arm's heading as the axes' fit found it), and the upper arm's long axis within
        the flexion plane is theirs (:func:`~armtrack.tracking.lever_arms.in_plane_axis`)
        where no calibration gives it: about the fitted flexion axis, or where the fit is
        refused about the flexion axis of the fit with the skin's lag, else the rolls' (the
        forearm then keeps its roll).
    """
    x_axis = np.array([1.0, 0.0, 0.0])
    flexion_prior = quat_rotate(roll_quaternion(-calibration.upper_arm_roll),
                                np.array([0.0, 0.0, 1.0]))
    reference = upper_arm_sensor[:max(1, start)].mean(axis=0)
    reference /= np.linalg.norm(reference)
    twist = upper_arm_twist(upper_arm_sensor, reference)
    if prior is not None:
        axes = elbow_axes.calibrated_elbow_axes(upper_arm_sensor, forearm_sensor, prior, fs,
                                                upper_arm_twist=twist)
    else:
        axes = elbow_axes.checked_elbow_axes(upper_arm_sensor, forearm_sensor, flexion_prior,
                                             x_axis, fs, upper_arm_twist=twist)
    calibration = replace(calibration, upper_arm_skin_twist=axes.skin_twist,
                          twist_reference=reference if axes.skin_twist else None)
    if not axes.plausible:
        calibration = replace(calibration, axes=axes)
        lagged = axes.lag_flexion_axis
        flexion_axis = flexion_prior if lagged is None else lagged
        found = None
        if signals is not None:
            # the upper arm turned within the flexion plane as its accelerations show
            found = lever_arms.in_plane_axis(
                signals.levers(upper_arm_sensor, forearm_sensor, start, fs), flexion_axis,
                signals.upper_arm_length)
            calibration = replace(calibration, upper_arm_lever=found)
        if lagged is None and not axes.pronation_shown:  # the rolls' frames
            if found is None or found.used == 0.0:
                return calibration
            upper = elbow_axes.upper_arm_frame(flexion_prior, found.axis)
            return replace(calibration, upper_arm_alignment=from_rotation(
                Rotation.from_matrix(upper)), forearm_alignment=roll_quaternion(
                -calibration.forearm_roll))
        # the flexion axis of the fit with the skin's lag (else the rolls') sets both frames,
        # the forearm's long axis the fit's pronation axis where the motion fixed it, else
        # its sensor's x axis (the lag fit's own forearm axis and heading follow the lag's
        # correlations where the forearm does not turn: elbow_axes's docstring)
        upper, fore = elbow_axes.segment_frames(
            replace(axes, flexion_axis=flexion_prior if lagged is None else lagged,
                    pronation_axis=axes.pronation_axis if axes.pronation_shown else x_axis),
            x_axis if found is None else found.axis, upper_arm_sensor[:max(1, start)],
            forearm_sensor[:max(1, start)])
        return replace(calibration, upper_arm_alignment=from_rotation(
            Rotation.from_matrix(upper)), forearm_alignment=from_rotation(
            Rotation.from_matrix(fore)))
    turn = heading_turn(-axes.heading)
    long_axis = x_axis if axes.upper_arm_axis is None else axes.upper_arm_axis
    if axes.upper_arm_axis is None and signals is not None:
        found = lever_arms.in_plane_axis(
            signals.levers(upper_arm_sensor, quat_multiply(turn, forearm_sensor), start, fs),
            axes.flexion_axis, signals.upper_arm_length)
        calibration = replace(calibration, upper_arm_lever=found)
        long_axis = found.axis
    upper, fore = elbow_axes.segment_frames(axes, long_axis, upper_arm_sensor[:max(1, start)],
                                            quat_multiply(turn, forearm_sensor[:max(1, start)]))
    return replace(calibration, upper_arm_alignment=from_rotation(Rotation.from_matrix(upper)),
                   forearm_alignment=from_rotation(Rotation.from_matrix(fore)), axes=axes,
                   forearm_heading=-axes.heading)


def heading_turn(angle) -> np.ndarray:
    """Quaternions (..., 4) of turns by ``angle`` (rad, scalar or (...,)) about the world
    vertical."""
    return axis_turn(angle, 2)


def segments(upper_arm_sensor: np.ndarray, forearm_sensor: np.ndarray,
             calibration: ArmCalibration) -> tuple[np.ndarray, np.ndarray]:
    """Segment quaternions (N, 4) of both segments from sensor quaternions and the
    calibration (the fitted alignments where there are, else the rolls; the upper arm
    turned about its long axis by the twist its skin missed, where that was found)."""
    if calibration.upper_arm_alignment is not None:
        fore = quat_multiply(forearm_sensor, calibration.forearm_alignment)
        if calibration.forearm_heading:
            fore = quat_multiply(heading_turn(calibration.forearm_heading), fore)
        upper = quat_multiply(upper_arm_sensor, calibration.upper_arm_alignment)
    else:
        upper = segment_orientation(upper_arm_sensor, calibration.upper_arm_roll)
        fore = segment_orientation(forearm_sensor, calibration.forearm_roll)
    if calibration.upper_arm_skin_twist:
        twist = upper_arm_twist(upper_arm_sensor, calibration.twist_reference)
        upper = quat_multiply(upper, axis_turn(calibration.upper_arm_skin_twist * twist, 0))
    return upper, fore


def upper_arm_twist(upper_arm_sensor: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """rad (N,): the upper-arm sensor's axial twist (``world_from_sensor`` (N, 4)) since
    ``reference`` (4,) (:func:`~armtrack.core.rotations.axial_twist`), what the skin's lag
    is fitted to and turned by; where x points straight up (no twist defined there), the
    twist of the row before (0 at first)."""
    twist = axial_twist(upper_arm_sensor, reference)
    known = np.isfinite(twist)
    if not known.all():
        before = np.maximum.accumulate(np.where(known, np.arange(len(twist)), 0))
        twist = np.where(known[before], twist[before], 0.0)
    return twist
