"""Shoulder translation from the two IMUs: armtrack's smoother.

It works (as the paper's estimator does) on gravity-free accelerations in the world frame,
``a = R f - g`` with ``g`` the
mean of ``R f`` over the static start window (that also absorbs the accelerometer's bias
along the vertical at the start pose).

armtrack (default)
    The shoulder's acceleration is what remains of each sensor's acceleration once the arm's
    rotation about the shoulder is taken out: for the upper-arm sensor at ``r`` from the
    shoulder, ``a_s = a - (alpha x r + omega x (omega x r))``; for the forearm sensor the same
    through the rigid chain (elbow at ``L_ua x_ua``, then ``r`` from the elbow).  The two
    estimates are combined with weights that fall as the rotation terms (and so their
    errors) grow.  The shoulder path ``p`` (per axis) is the regularised least-squares fit

    ``sum w_k (D2 p - a_s)_k^2 + sum_rest w_v (D1 p)^2 + sum p^2 / sigma_p^2``,

    a banded system solved in O(N): the second difference matches the measured
    acceleration, the velocity is zero while the arm is still (both sensors at rest), and a
    bounded-excursion prior (``sigma_p``) keeps double-integration drift from accumulating.
    The acceleration is fitted without its slow part (:func:`slow_part`, a Gaussian mean
    over ~1.5 s): gravity leaking through an orientation error that drifts over seconds,
    which otherwise bends the path away where nothing holds it (a recording that ends
    mid-movement).
    The start window is pinned at 0.  Equivalent to an RTS smoother of a constant-
    acceleration model with zero-velocity updates and a mean-reverting position.

    Two parts serve movement without pauses (continuous shrugs):

    * a rest sample is refused where the velocity integrated from the shoulder's own
      acceleration says it moves (:func:`moving_shoulder`): mid-stroke of a slow
      oscillation the acceleration is small, but the speed is largest;
    * the shoulder rhythm (:class:`ShoulderRhythm`): the shoulder girdle moves with the
      humerus, so its displacement is fitted per recording as a linear function of the
      upper arm's direction, in the band where the acceleration measures it; where that
      explains most of the acceleration, the excursion prior pulls towards its prediction
      (S.D. ``rhythm_spread``) instead of 0.  Double integration alone drifts by
      centimetres within seconds without a rest; the rhythm has no drift.

The paper's λ estimator is :mod:`armtrack.tracking.zhou2008`.
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, replace

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d, uniform_filter1d

from armtrack.core.errors import ArmtrackWarning
from armtrack.core.rotations import quat_axis, quat_rotate
from armtrack.tracking import smoother_rate
from armtrack.tracking.kinematics import segment_axis

GRAVITY = 9.81
DEFAULT_DISTANCE_FROM_JOINT = 0.02  # m, the paper's set-up
DEFAULT_SKIN_RADIUS = {"upper_arm": 0.04, "forearm": 0.03}  # m, sensor off the bone axis
MAX_PLAUSIBLE_EXCURSION = 0.15  # m
FALLBACK_EXCURSION = 0.02  # m


@dataclass
class LeverArms:
    """Sensor origins in their segment frames, m (3,) each, from the proximal joint.

    Defaults: 2 cm before the distal joint, and the skin radius along the sensor's outward
    z axis (added in the world frame from the sensor orientation).
    """

    upper_arm: np.ndarray | None = None
    forearm: np.ndarray | None = None


@dataclass
class ShoulderSettings:
    """Tuning of the armtrack shoulder smoother.

    Attributes
    ----------
    acceleration_noise : float
        S.D. of a shoulder-acceleration estimate with the arm not rotating, m/s^2 (gravity
        leakage from a fraction of a degree of tilt error); raised to the noise measured in
        the static start window when that is larger.
    acceleration_noise_density : float
        White accelerometer noise, m/s^2/sqrt(Hz) (adds ``density^2 fs / 2`` to the variance).
    lever_uncertainty : float
        Uncertainty of the lever arms, m; the rotation terms' error grows with it.
    excursion : float
        S.D. of the shoulder's displacement from its start position, m.
    rest_velocity : float
        S.D. of the shoulder velocity while the arm is still or its acceleration quiet, m/s.
    rest_rate, rest_acceleration : float
        Both sensors below these (rad/s, m/s^2 of free acceleration) around a sample make
        it a rest sample.
    rest_window : float
        Half-width of the window those limits must hold in, s.
    quiet_window, quiet_energy : float
        The shoulder counts as still where its normalised acceleration energy
        ``w |a|^2 / 3``, averaged over +-``quiet_window`` s, stays below ``quiet_energy``
        throughout that window (pure noise averages 1).
    motion_window, motion_speed, motion_trust : float
        A rest sample is refused where the shoulder's velocity, integrated from its
        acceleration and taken about its mean over ``motion_window`` s, exceeds
        ``motion_speed`` m/s, wherever the acceleration is trusted over that window (weight
        at least ``motion_trust`` of the still arm's): a slow shoulder oscillation passes
        the rest tests mid-stroke, where its speed is largest.
    rhythm_band : tuple of float
        Hz, the band the shoulder rhythm is fitted in (Gaussian band-pass).
    rhythm_min_fit : float
        Fraction of the band's weighted acceleration the rhythm must explain to be used.
    rhythm_spread : float
        S.D. of the shoulder about the rhythm's prediction, m (replaces ``excursion``).
    path_min_fit : float
        Fraction of the band's weighted acceleration the smoother's path must explain; a
        path that explains less is noise fitted, and the shoulder is held at its start.
    slow_error_window : float
        s, S.D. of the Gaussian window whose mean of the shoulder acceleration is taken as
        its slowly changing error and removed before anything is fitted to it
        (:func:`slow_part`): gravity leaking through an orientation error that drifts over
        seconds.  Left in, it bends the path away wherever nothing holds it (a recording
        that ends mid-movement: centimetres in its last seconds).  1.5 s passes movement
        faster than about 0.25 Hz whole (a shrug's or a reach's acceleration).
    """

    acceleration_noise: float = 0.03
    acceleration_noise_density: float = 0.012
    lever_uncertainty: float = 0.1
    excursion: float = 1.0
    rest_velocity: float = 0.0005
    rest_rate: float = 0.2
    rest_acceleration: float = 0.25
    rest_window: float = 0.12
    quiet_window: float = 0.15
    quiet_energy: float = 3.0
    motion_window: float = 2.5
    motion_speed: float = 0.04
    motion_trust: float = 0.2
    rhythm_band: tuple = (0.2, 3.0)
    rhythm_min_fit: float = 0.5
    rhythm_spread: float = 0.02
    path_min_fit: float = 0.5
    slow_error_window: float = 1.5


def start_gravity(sensor_quat: np.ndarray, acc: np.ndarray, start: int) -> np.ndarray:
    """Gravity as the sensor measures it, world frame, m/s^2 (3,): the mean of ``R f`` over
    the first ``start`` samples (still); ``(0, 0, 9.81)`` when there is no start window."""
    if start <= 0:
        return np.array([0.0, 0.0, GRAVITY])
    return np.nanmean(quat_rotate(sensor_quat[:start], acc[:start]), axis=0)


def start_gyro_bias(gyr: np.ndarray, start: int) -> np.ndarray:
    """Gyroscope bias, rad/s (3,): the mean rate over the first ``start`` samples (0 when
    there is no start window)."""
    return np.nanmean(gyr[:start], axis=0) if start > 0 else np.zeros(3)


def free_acceleration(sensor_quat: np.ndarray, acc: np.ndarray, start: int,
                      gravity: np.ndarray | None = None) -> np.ndarray:
    """Gravity-free acceleration in the world frame, m/s^2 (N, 3).

    ``R f - g`` with ``g`` given, else :func:`start_gravity` of the first ``start`` samples.
    """
    world = quat_rotate(sensor_quat, acc)
    return world - (start_gravity(sensor_quat, acc, start) if gravity is None else gravity)


def world_rates(sensor_quat: np.ndarray, gyr: np.ndarray, start: int,
                fs: float, bias: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Angular velocity (rad/s) and acceleration (rad/s^2) in the world frame, (N, 3) each.

    The gyroscope bias is ``bias`` if given, else :func:`start_gyro_bias` of the first
    ``start`` samples.
    """
    bias = start_gyro_bias(gyr, start) if bias is None else bias
    omega = quat_rotate(sensor_quat, gyr - bias)
    alpha = np.gradient(omega, 1.0 / fs, axis=0)
    return omega, alpha


def second_difference(x: np.ndarray, fs: float) -> np.ndarray:
    """``(x[k+1] - 2 x[k] + x[k-1]) fs^2`` (N, D), ends copied from their neighbours."""
    out = np.empty_like(x)
    out[1:-1] = (x[2:] - 2.0 * x[1:-1] + x[:-2]) * fs * fs
    out[0], out[-1] = out[1], out[-2]
    return out


def _lever_world(segment_quat, sensor_quat, length, lever, name):
    """Sensor origin from the proximal joint, world frame (N, 3)."""
    if lever is not None:
        return quat_rotate(segment_quat, np.asarray(lever, dtype=float))
    return ((length - DEFAULT_DISTANCE_FROM_JOINT) * segment_axis(segment_quat)
            + DEFAULT_SKIN_RADIUS[name] * quat_axis(sensor_quat, 2))


@dataclass
class ArmSignals:
    """What the shoulder estimators need of one two-IMU recording.

    Attributes
    ----------
    upper_sensor, fore_sensor : ndarray (N, 4)
        ``world_from_sensor`` quaternions.
    upper_segment, fore_segment : ndarray (N, 4)
        ``world_from_segment`` quaternions.
    upper_acc, fore_acc : ndarray (N, 3)
        Specific force, sensor frames, m/s^2.
    upper_gyr, fore_gyr : ndarray (N, 3)
        Rates, sensor frames, rad/s.
    fs : float
        Hz.
    upper_arm_length, forearm_length : float
        m.
    start : int
        Samples in the static start window.
    """

    upper_sensor: np.ndarray
    fore_sensor: np.ndarray
    upper_segment: np.ndarray
    fore_segment: np.ndarray
    upper_acc: np.ndarray
    fore_acc: np.ndarray
    upper_gyr: np.ndarray
    fore_gyr: np.ndarray
    fs: float
    upper_arm_length: float
    forearm_length: float
    start: int


@dataclass
class StartReference:
    """What the shoulder smoother measures in the static start window and holds for the
    whole recording (so that later windows of a long recording use the start's values).

    Attributes
    ----------
    upper_gravity, fore_gravity : ndarray (3,)
        m/s^2, world frame (:func:`start_gravity`).
    upper_gyro_bias, fore_gyro_bias : ndarray (3,)
        rad/s, sensor frames (:func:`start_gyro_bias`).
    upper_noise_floor, fore_noise_floor : float or None
        (m/s^2)^2, variance of each sensor's shoulder-acceleration estimate at rest (None
        until :func:`shoulder_acceleration` has measured it).
    """

    upper_gravity: np.ndarray
    fore_gravity: np.ndarray
    upper_gyro_bias: np.ndarray
    fore_gyro_bias: np.ndarray
    upper_noise_floor: float | None = None
    fore_noise_floor: float | None = None


@dataclass
class SensorMotion:
    """What the shoulder smoother takes from the sensors' own motion: the part of its
    inputs that needs the sensor orientations only (not the segment calibration).

    Attributes
    ----------
    upper_free_acc, fore_free_acc : ndarray (N, 3)
        Gravity-free acceleration, world frame, m/s^2.
    upper_rotation, fore_rotation : ndarray (N,)
        ``|alpha| + |omega|^2`` of the chain up to each sensor, 1/s^2: how much of its
        acceleration comes from rotation (times a lever length, m/s^2).
    still : ndarray (N,) bool
        Both sensors still (slow rates, small free acceleration) throughout the rest window
        around each sample.
    reference : StartReference
        The gravity and gyroscope biases removed.
    forces : SmootherForces or None
        The specific forces and rates it was computed from, where :func:`smoother_motion`
        took them to the smoother's rate (:func:`at_smoother_rate` takes them from here).
    """

    upper_free_acc: np.ndarray
    fore_free_acc: np.ndarray
    upper_rotation: np.ndarray
    fore_rotation: np.ndarray
    still: np.ndarray
    reference: StartReference
    forces: SmootherForces | None = None


@dataclass
class SmootherForces:
    """Both sensors' specific forces (m/s^2) and rates (rad/s), (M, 3) each in the sensor
    frames, at the smoother's rate: centred means over its step
    (:func:`armtrack.tracking.smoother_rate.centred_means`)."""

    upper_acc: np.ndarray
    fore_acc: np.ndarray
    upper_gyr: np.ndarray
    fore_gyr: np.ndarray

    @classmethod
    def of(cls, upper_acc: np.ndarray, fore_acc: np.ndarray, upper_gyr: np.ndarray,
           fore_gyr: np.ndarray, step: int) -> SmootherForces:
        """From the recording-rate (N, 3) arrays and the smoother's ``step``."""
        means = smoother_rate.centred_means
        return cls(means(upper_acc, step), means(fore_acc, step), means(upper_gyr, step),
                   means(fore_gyr, step))


def _row_norm(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ij,ij->i", x, x))


def sensor_motion(upper_sensor: np.ndarray, fore_sensor: np.ndarray, upper_acc: np.ndarray,
                  fore_acc: np.ndarray, upper_gyr: np.ndarray, fore_gyr: np.ndarray,
                  fs: float, start: int, settings: ShoulderSettings | None = None,
                  reference: StartReference | None = None) -> SensorMotion:
    """:class:`SensorMotion` from ``world_from_sensor`` quaternions (N, 4), specific force
    (N, 3) m/s^2 and rates (N, 3) rad/s in the sensor frames; ``fs`` Hz; ``start`` samples
    of the still start window, whose gravity and biases are removed unless ``reference``
    gives them."""
    settings = settings or ShoulderSettings()
    if reference is None:
        reference = StartReference(start_gravity(upper_sensor, upper_acc, start),
                                   start_gravity(fore_sensor, fore_acc, start),
                                   start_gyro_bias(upper_gyr, start),
                                   start_gyro_bias(fore_gyr, start))
    rate_ua, change_ua = world_rates(upper_sensor, upper_gyr, start, fs,
                                     reference.upper_gyro_bias)
    rate_fa, change_fa = world_rates(fore_sensor, fore_gyr, start, fs,
                                     reference.fore_gyro_bias)
    free_ua = free_acceleration(upper_sensor, upper_acc, start, reference.upper_gravity)
    free_fa = free_acceleration(fore_sensor, fore_acc, start, reference.fore_gravity)
    speed_ua, speed_fa = _row_norm(rate_ua), _row_norm(rate_fa)
    rotation_ua = _row_norm(change_ua) + speed_ua**2
    rotation_fa = rotation_ua + _row_norm(change_fa) + speed_fa**2
    still = ((speed_ua < settings.rest_rate) & (speed_fa < settings.rest_rate)
             & (_row_norm(free_ua) < settings.rest_acceleration)
             & (_row_norm(free_fa) < settings.rest_acceleration))
    # every sample within the window must look still: a ZUPT at the slow start or end of a
    # movement would pull the path (the velocity there is small but not zero)
    still = _all_within(still, max(1, int(round(settings.rest_window * fs))))
    return SensorMotion(free_ua, free_fa, rotation_ua, rotation_fa, still, reference)


def smoother_motion(upper_sensor: np.ndarray, fore_sensor: np.ndarray, upper_acc: np.ndarray,
                    fore_acc: np.ndarray, upper_gyr: np.ndarray, fore_gyr: np.ndarray,
                    fs: float, start: int, settings: ShoulderSettings | None = None,
                    reference: StartReference | None = None) -> SensorMotion:
    """:func:`sensor_motion` at the smoother's rate (:mod:`armtrack.tracking.smoother_rate`)
    of recording-rate inputs (arguments as there): what :func:`estimate_shoulder` takes as
    ``motion``."""
    step = smoother_rate.smoother_step(fs)
    states = smoother_rate.kept_rows
    forces = SmootherForces.of(upper_acc, fore_acc, upper_gyr, fore_gyr, step)
    motion = sensor_motion(states(upper_sensor, step), states(fore_sensor, step),
                           forces.upper_acc, forces.fore_acc, forces.upper_gyr,
                           forces.fore_gyr, fs / step, smoother_rate.start_rows(start, step),
                           settings, reference)
    motion.forces = forces if step > 1 else None
    return motion


def at_smoother_rate(arm: ArmSignals, motion: SensorMotion | None = None) -> ArmSignals:
    """``arm`` at the smoother's rate (:mod:`armtrack.tracking.smoother_rate`): every
    ``step``-th row's orientations, the rates and specific forces centred means over the
    step (those of ``motion``, :func:`smoother_motion` of ``arm``'s sensors, where it has
    them); ``arm`` itself where the step is 1."""
    step = smoother_rate.smoother_step(arm.fs)
    if step == 1:
        return arm
    forces = motion.forces if motion is not None and motion.forces is not None else (
        SmootherForces.of(arm.upper_acc, arm.fore_acc, arm.upper_gyr, arm.fore_gyr, step))
    states = smoother_rate.kept_rows
    return ArmSignals(states(arm.upper_sensor, step), states(arm.fore_sensor, step),
                      states(arm.upper_segment, step), states(arm.fore_segment, step),
                      forces.upper_acc, forces.fore_acc, forces.upper_gyr, forces.fore_gyr,
                      arm.fs / step, arm.upper_arm_length, arm.forearm_length,
                      smoother_rate.start_rows(arm.start, step))


@dataclass
class ShoulderAcceleration:
    """The shoulder's acceleration as both sensors see it, world frame.

    Attributes
    ----------
    acceleration : ndarray (N, 3)
        m/s^2, inverse-variance mean of the two sensors' estimates.
    weight : ndarray (N,)
        1/(m/s^2)^2, its inverse variance.
    rest : ndarray (N,) bool
        Zero-velocity samples: ``still`` or ``quiet``, and not ``moving``.
    still : ndarray (N,) bool
        Both sensors at rest around the sample.
    quiet : ndarray (N,) bool
        The shoulder's acceleration within its noise for a while.
    moving : ndarray (N,) bool
        The integrated acceleration says the shoulder moves (:func:`moving_shoulder`).
    upper, forearm : ndarray (N, 3)
        m/s^2, the upper-arm and forearm sensors' own estimates.
    reference : StartReference
        The start's gravity, biases and noise floors used.
    """

    acceleration: np.ndarray
    weight: np.ndarray
    rest: np.ndarray
    still: np.ndarray
    quiet: np.ndarray
    moving: np.ndarray
    upper: np.ndarray
    forearm: np.ndarray
    reference: StartReference


def shoulder_acceleration(arm: ArmSignals, levers: LeverArms | None = None,
                          settings: ShoulderSettings | None = None,
                          motion: SensorMotion | None = None) -> ShoulderAcceleration:
    """Shoulder acceleration from both sensors, world frame, with per-sample weights.

    ``motion`` is :func:`sensor_motion` of ``arm`` (with the same ``settings``) if already
    computed.

    Returns
    -------
    ShoulderAcceleration
    """
    settings = settings or ShoulderSettings()
    levers = levers or LeverArms()
    if motion is None:
        motion = sensor_motion(arm.upper_sensor, arm.fore_sensor, arm.upper_acc, arm.fore_acc,
                               arm.upper_gyr, arm.fore_gyr, arm.fs, arm.start, settings)
    a_ua, a_fa = motion.upper_free_acc, motion.fore_free_acc
    r_ua = _lever_world(arm.upper_segment, arm.upper_sensor, arm.upper_arm_length,
                        levers.upper_arm, "upper_arm")
    r_fa = _lever_world(arm.fore_segment, arm.fore_sensor, arm.forearm_length,
                        levers.forearm, "forearm")
    elbow = arm.upper_arm_length * segment_axis(arm.upper_segment)
    # the rotation part of each sensor's motion, differentiated with the same second
    # difference the path is fitted with (consistent discretisation, no numerical alpha)
    est_ua = a_ua - second_difference(r_ua, arm.fs)
    est_fa = a_fa - second_difference(elbow + r_fa, arm.fs)
    scale_ua, scale_fa = motion.upper_rotation, motion.fore_rotation
    floor = settings.acceleration_noise**2 + settings.acceleration_noise_density**2 * arm.fs / 2
    # the sensors' own noise, measured where it is pure noise: the still start window
    floor_ua, floor_fa = floor, floor
    reference = motion.reference
    if reference.upper_noise_floor is not None:
        floor_ua, floor_fa = reference.upper_noise_floor, reference.fore_noise_floor
    elif arm.start >= 10:
        floor_ua = max(floor, float(np.nanmean(est_ua[1:arm.start - 1] ** 2)))
        floor_fa = max(floor, float(np.nanmean(est_fa[1:arm.start - 1] ** 2)))
    reference = replace(reference, upper_noise_floor=floor_ua, fore_noise_floor=floor_fa)
    weight_ua = 1.0 / (floor_ua + (settings.lever_uncertainty * scale_ua) ** 2)
    weight_fa = 1.0 / (floor_fa + (settings.lever_uncertainty * scale_fa) ** 2)
    combined = (est_ua * weight_ua[:, None] + est_fa * weight_fa[:, None]) / (
        weight_ua + weight_fa)[:, None]
    rest = motion.still
    weight = weight_ua + weight_fa
    # a shoulder whose acceleration stays within its noise for a while is not moving: the
    # normalised energy w |a|^2 / 3 averaged over the window is about 1 for pure noise
    energy = np.sum(combined**2, axis=1) * weight / 3.0
    half = max(1, int(round(settings.quiet_window * arm.fs)))
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    local = np.convolve(np.concatenate([np.full(half, energy[0]), energy,
                                        np.full(half, energy[-1])]), kernel, mode="valid")
    quiet = _all_within(local < settings.quiet_energy, half)
    moving = moving_shoulder(combined, weight, 1.0 / floor_ua + 1.0 / floor_fa, arm.fs,
                             settings)
    # the rest tests above read the acceleration as measured; the fits read it without its
    # slowly changing error
    combined = combined - slow_part(combined, arm.fs, settings.slow_error_window)
    return ShoulderAcceleration(acceleration=combined, weight=weight,
                                rest=(rest | quiet) & ~moving, still=rest, quiet=quiet,
                                moving=moving, upper=est_ua, forearm=est_fa,
                                reference=reference)


def moving_shoulder(acceleration: np.ndarray, weight: np.ndarray, still_weight: float,
                    fs: float, settings: ShoulderSettings) -> np.ndarray:
    """Samples (N,) bool where the shoulder's own acceleration says it is moving.

    The velocity change ``v(t) - v(s)`` is the integral of the acceleration (N, 3), m/s^2,
    between them, so the velocity about its mean over ``settings.motion_window`` needs no
    start value and drifts little within the window.  Where it exceeds
    ``settings.motion_speed`` the shoulder is moving, whatever the rest tests say; only
    where the estimate is trusted throughout the window (``weight`` (N,) at least
    ``settings.motion_trust`` of ``still_weight``, the inverse variance with the arm not
    rotating): with the arm turning, the lever arms' errors would fake the speed.
    """
    velocity = np.cumsum(np.nan_to_num(acceleration), axis=0) / fs
    size = max(3, int(round(settings.motion_window * fs)) | 1)
    about_mean = velocity - uniform_filter1d(velocity, size, axis=0, mode="nearest")
    fast = maximum_filter1d((_row_norm(about_mean) > settings.motion_speed).astype(np.uint8),
                            5, mode="nearest")
    trusted = minimum_filter1d(
        (np.nan_to_num(weight) >= settings.motion_trust * still_weight).astype(np.uint8),
        size, mode="nearest")
    return (fast & trusted).astype(bool)


def _all_within(flags: np.ndarray, half: int) -> np.ndarray:
    """True where ``flags`` holds for every sample within +-half samples (the recording's
    ends count as holding)."""
    return minimum_filter1d(flags.astype(np.uint8), 2 * half + 1, mode="constant",
                            cval=1).astype(bool)


def _accumulate(bands: np.ndarray, rhs: np.ndarray, first: np.ndarray, coeffs, weights,
                targets) -> None:
    """Add residual rows ``sum_i c_i p[first+i] - target`` to the normal equations.

    ``bands`` is the upper banded form of the symmetric matrix (``solveh_banded``,
    ``bands[u + i - j, j] = M[i, j]``), ``rhs`` (N, D).  ``first`` must be strictly
    increasing (each row touches distinct samples per coefficient), so plain fancy-index
    additions are exact and no ``np.add.at`` is needed.
    """
    u = bands.shape[0] - 1
    contiguous = len(first) and first[-1] - first[0] == len(first) - 1
    for i, ci in enumerate(coeffs):
        # a run of consecutive rows (the acceleration rows) is added through slices
        rows = slice(first[0] + i, first[-1] + i + 1) if contiguous else first + i
        if targets is not None:
            rhs[rows] += (weights * ci)[:, None] * targets
        for j in range(i, len(coeffs)):
            columns = slice(first[0] + j, first[-1] + j + 1) if contiguous else first + j
            bands[u + i - j, columns] += weights * ci * coeffs[j]


def _normal_equations(acceleration, weight, rest, fs, settings):
    n = len(acceleration)
    dt = 1.0 / fs
    bands = np.zeros((3, n))
    rhs = np.zeros((n, 3))
    ok = np.all(np.isfinite(acceleration[1:-1]), axis=1) & np.isfinite(weight[1:-1])
    w_acc = np.where(ok, weight[1:-1], 0.0)
    target = np.where(ok[:, None], acceleration[1:-1], 0.0)
    _accumulate(bands, rhs, np.arange(n - 2), (1 / dt**2, -2 / dt**2, 1 / dt**2), w_acc,
                target)
    still = np.flatnonzero(rest[:-1])
    if len(still):
        w_rest = np.full(len(still), 1.0 / settings.rest_velocity**2)
        _accumulate(bands, rhs, still, (-1 / dt, 1 / dt), w_rest, None)
    return bands, rhs


def solve_path(acceleration: np.ndarray, weight: np.ndarray, rest: np.ndarray, fs: float,
               start: int, settings: ShoulderSettings | None = None,
               anchor: np.ndarray | None = None,
               prior_mean: np.ndarray | None = None) -> np.ndarray:
    """The regularised least-squares shoulder path (N, 3), m (see the module docstring).

    One banded factorisation serves the three axes.  ``anchor``, if given ((3,) or
    (K, 3)), pins the first K samples to those positions (streaming windows).
    ``prior_mean`` (N, 3), m, if given, is where the excursion prior pulls each sample
    (the shoulder rhythm's prediction), with S.D. :func:`prior_spread`; 0 otherwise.
    """
    from scipy.linalg import solveh_banded

    settings = settings or ShoulderSettings()
    bands, rhs = _normal_equations(acceleration, weight, rest, fs, settings)
    n = len(acceleration)
    pin = 1e10
    base = np.full(n, 1.0 / prior_spread(settings, prior_mean is not None) ** 2)
    if prior_mean is not None:
        rhs[start:] += base[start:, None] * prior_mean[start:]
    base[:start] = pin
    if anchor is not None:
        anchor = np.atleast_2d(anchor)
        for k, position in enumerate(anchor):
            base[k] += pin
            rhs[k] += pin * position
    bands[2] += base
    return solveh_banded(bands, rhs, lower=False)


def prior_spread(settings: ShoulderSettings, rhythm: bool) -> float:
    """S.D. of the excursion prior, m: ``excursion``, or with a shoulder rhythm the smaller
    of it and ``rhythm_spread``."""
    return min(settings.excursion, settings.rhythm_spread) if rhythm else settings.excursion


# ------------------------------------------------------------------ the shoulder rhythm
def _gaussian(sigma: float, radius: int) -> np.ndarray:
    """A unit-sum Gaussian kernel (2 radius + 1,) of S.D. ``sigma`` samples, truncated at 4
    S.D.s (zero beyond them within ``radius``)."""
    offsets = np.arange(-radius, radius + 1)
    inside = np.abs(offsets) <= int(4.0 * sigma + 0.5)
    gauss = np.where(inside, np.exp(-0.5 * (offsets / sigma) ** 2), 0.0)
    return gauss / gauss.sum()


def _convolve(x: np.ndarray, kernel: np.ndarray, extend_ends: bool = True) -> np.ndarray:
    """``x`` (N, D) convolved with a symmetric kernel (2 R + 1,), the ends extended with the
    end values (zeros beyond them where not ``extend_ends``); one FFT convolution
    (``scipy.fft``: ``scipy.signal`` takes most of a second to import)."""
    from scipy import fft

    radius = len(kernel) // 2
    padded = np.pad(x, ((radius, radius), (0, 0)), mode="edge" if extend_ends else "constant")
    size = fft.next_fast_len(len(padded) + len(kernel) - 1, real=True)
    spectrum = fft.rfft(padded, size, axis=0) * fft.rfft(kernel, size)[:, None]
    return fft.irfft(spectrum, size, axis=0)[2 * radius:2 * radius + len(x)]


def band_pass(x: np.ndarray, fs: float, band: tuple) -> np.ndarray:
    """Zero-phase Gaussian band-pass (difference of two Gaussian smoothings) of (N, D)
    rows; ``band`` (Hz) sets the Gaussians' S.D.s to ``1 / (2 pi f)``, each truncated at 4
    S.D.s, the ends extended with the end values.  Its support is finite
    (:func:`band_reach`), so windows of a long recording reproduce it."""
    low, high = (fs / (2.0 * np.pi * f) for f in band)
    radius = int(4.0 * low + 0.5)
    return _convolve(x, _gaussian(high, radius) - _gaussian(low, radius))


def slow_part(x: np.ndarray, fs: float, window: float) -> np.ndarray:
    """The Gaussian-weighted mean (S.D. ``window`` s, truncated at 4 S.D.s) of (N, D) rows
    about each row, over the rows that exist: rows with NaN are left out of the means (and
    are NaN in the result), and near the recording's ends each mean is over the rows on
    the recording's side (the end value is not extended: in a recording that stops during
    a movement, the last row's acceleration extended read as the slow error of the last
    seconds, and the path fitted without it bent away there, up to 6 cm in the last
    second of a continuous shrug).  Its support is finite (4 S.D.s each side:
    long_recordings.MARGIN_DURATION covers it), so windows of a long recording reproduce
    it."""
    sigma = window * fs
    kernel = _gaussian(sigma, int(4.0 * sigma + 0.5))
    ok = np.all(np.isfinite(x), axis=1)
    # zeros beyond the ends (and in the gaps) count nothing: the means' weights are the
    # kernel's over the rows that exist
    sums = _convolve(np.where(ok[:, None], x, 0.0), kernel, extend_ends=False)
    counts = _convolve(ok[:, None].astype(float), kernel, extend_ends=False)[:, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        means = sums / counts[:, None]
    means[~ok] = np.nan
    return means


@dataclass
class ShoulderRhythm:
    """The shoulder's displacement as a linear function of the upper arm's direction,
    fitted to one recording.

    The shoulder girdle moves with the humerus (the shoulder rhythm: de Groot & Brand 2001
    regress the clavicle and scapula on humeral elevation); a shrug lifts the arm's
    direction with it.  ``p = (u - u0) @ coupling`` with ``u`` the upper arm's axis (world
    frame) and ``u0`` its direction in the static start; fitted where the shoulder's
    acceleration is measurable, in :data:`ShoulderSettings.rhythm_band`, by weighted least
    squares of ``D2 u @ coupling`` on the acceleration.

    A displacement ``c (u - u0)`` moves both sensors as an upper arm longer by ``c``
    would, so the part of the rhythm along the arm's own change of direction (most of
    the scapula's protraction with a forward reach) is a lever arm's error to the
    sensors: the tape's lengths and the sensors' places on the bone make it invent
    movement (``reports/benchmarks.md``, "The shoulder during reaching"), which is why
    it is used only where it explains most of the acceleration.

    Attributes
    ----------
    coupling : ndarray (3, 3)
        m per unit change of each axis component.
    fit : float
        Fraction of the band-passed, weighted acceleration it explains (0-1).
    used : bool
        ``fit`` reaches ``rhythm_min_fit``: the smoother's prior follows it.
    """

    coupling: np.ndarray
    fit: float
    used: bool


@dataclass
class RhythmSums:
    """The rhythm fit's weighted normal equations, summed over rows (windows add up).

    Attributes
    ----------
    gram : ndarray (3, 3)
        ``sum w A^T A`` with ``A`` the band-passed second difference of the axis, 1/s^2.
    cross : ndarray (3, 3)
        ``sum w A^T b`` with ``b`` the band-passed shoulder acceleration, m/s^4.
    energy : float
        ``sum w |b|^2``.
    """

    gram: np.ndarray
    cross: np.ndarray
    energy: float

    def __add__(self, other: RhythmSums) -> RhythmSums:
        return RhythmSums(self.gram + other.gram, self.cross + other.cross,
                          self.energy + other.energy)

    @classmethod
    def zero(cls) -> RhythmSums:
        return cls(np.zeros((3, 3)), np.zeros((3, 3)), 0.0)

    def solve(self, settings: ShoulderSettings | None = None) -> ShoulderRhythm:
        """The least-squares coupling and how much it explains."""
        settings = settings or ShoulderSettings()
        if not self.energy > 0.0:
            return ShoulderRhythm(np.zeros((3, 3)), 0.0, False)
        coupling = np.linalg.pinv(self.gram, rcond=1e-8, hermitian=True) @ self.cross
        residual = (self.energy - 2.0 * np.sum(coupling * self.cross)
                    + np.sum(coupling * (self.gram @ coupling)))
        fit = float(np.clip(1.0 - residual / self.energy, 0.0, 1.0))
        return ShoulderRhythm(coupling, fit, fit >= settings.rhythm_min_fit)


def rhythm_sums(acceleration: np.ndarray, weight: np.ndarray, upper_axis: np.ndarray,
                fs: float, settings: ShoulderSettings | None = None,
                rows: slice = slice(None), band: tuple | None = None) -> RhythmSums:
    """:class:`RhythmSums` of ``rows`` from the shoulder acceleration (N, 3), m/s^2, its
    weights (N,) and the upper arm's axis (N, 3), world frame, over a context around them
    (:func:`band_reach`); ``band`` is :func:`band_target` of the first two if already
    computed."""
    settings = settings or ShoulderSettings()
    target, w = band or band_target(acceleration, weight, fs, settings)
    basis = band_pass(second_difference(upper_axis, fs), fs, settings.rhythm_band)
    w = w[rows]
    a, b = basis[rows], target[rows]
    return RhythmSums((a * w[:, None]).T @ a, (a * w[:, None]).T @ b,
                      float(np.sum(w * np.sum(b * b, axis=1))))


def rhythm_origin(upper_segment: np.ndarray, start: int) -> np.ndarray:
    """The upper arm's axis in the static start (mean of the first ``start`` samples; the
    first sample without one), world frame (3,)."""
    axis = segment_axis(upper_segment[:max(1, start)])
    return np.nanmean(axis, axis=0)


def rhythm_prior(upper_segment: np.ndarray, origin: np.ndarray,
                 rhythm: ShoulderRhythm) -> np.ndarray:
    """The rhythm's shoulder displacement (N, 3), m, from ``world_from_segment`` (N, 4)."""
    return (segment_axis(upper_segment) - origin) @ rhythm.coupling


def band_target(acceleration: np.ndarray, weight: np.ndarray, fs: float,
                settings: ShoulderSettings) -> tuple[np.ndarray, np.ndarray]:
    """The band-passed shoulder acceleration (N, 3), m/s^2, and its weights (N,) (0 where
    either is missing): what the rhythm and the path are measured against."""
    ok = np.all(np.isfinite(acceleration), axis=1) & np.isfinite(weight)
    target = band_pass(np.where(ok[:, None], acceleration, 0.0), fs, settings.rhythm_band)
    return target, np.where(ok, weight, 0.0)


def path_misfit(path: np.ndarray, target: np.ndarray, weight: np.ndarray, fs: float,
                settings: ShoulderSettings, rows: slice = slice(None)) -> float:
    """``sum w |band(D2 path) - target|^2`` over ``rows`` of the path (N, 3), m, given
    around them (:func:`band_reach` rows each side); ``target`` (M, 3) and ``weight`` (M,)
    are :func:`band_target`'s for those rows."""
    model = band_pass(second_difference(path, fs), fs, settings.rhythm_band)[rows]
    return float(np.sum(weight * np.sum((model - target) ** 2, axis=1)))


def band_reach(fs: float, settings: ShoulderSettings) -> int:
    """Rows each side that :func:`band_pass` (after a second difference) reads."""
    return int(4.0 * fs / (2.0 * np.pi * settings.rhythm_band[0]) + 0.5) + 2


def path_fit(misfit: float, energy: float) -> float:
    """Fraction of the band's weighted acceleration (``energy``) a path explains."""
    return 1.0 - misfit / energy if energy > 0.0 else 0.0


@dataclass
class ShoulderEstimate:
    """The smoother's shoulder path and what it was fitted to.

    Attributes
    ----------
    path : ndarray (N, 3)
        m, displacement from the start position, world frame.
    parts : ShoulderAcceleration
        The measured shoulder acceleration, its weights and the zero-velocity samples.
    rhythm : ShoulderRhythm
        The shoulder rhythm fitted to the recording (the prior's mean where ``used``).
    excursion_held : bool
        The path was re-solved with a tight excursion prior (implausible first solution).
    fit : float
        Fraction of the band-passed, weighted shoulder acceleration the smoother's path
        explains.
    held_still : bool
        ``fit`` fell short of ``path_min_fit``: the path is 0 (the shoulder held at its
        start), since the acceleration shows no movement the smoother can follow.
    step : int
        Recording rows per row of ``parts``: the smoother's rate is the recording's
        divided by it (:mod:`armtrack.tracking.smoother_rate`); ``path`` has every row.
    """

    path: np.ndarray
    parts: ShoulderAcceleration
    rhythm: ShoulderRhythm
    excursion_held: bool = False
    fit: float = float("nan")
    held_still: bool = False
    step: int = 1

    @property
    def weight(self) -> np.ndarray:
        """The smoother's weights at every recording row (N,), 1/(m/s^2)^2 (those of the
        nearest smoother rows, interpolated)."""
        return smoother_rate.at_recording_rate(self.parts.weight, self.step, len(self.path))

    @property
    def rest(self) -> np.ndarray:
        """Zero-velocity rows at every recording row (N,) bool (those of the smoother
        row at or before each)."""
        return smoother_rate.at_recording_rate(self.parts.rest, self.step, len(self.path))

    @property
    def summary(self) -> ShoulderFit:
        """What :class:`TrackInfo <armtrack.tracking.pipeline.TrackInfo>` keeps of it."""
        return ShoulderFit(self.rhythm, self.fit, self.held_still, self.excursion_held)


@dataclass
class ShoulderFit:
    """How one gap-free stretch's shoulder path was found.

    Attributes
    ----------
    rhythm : ShoulderRhythm
        The shoulder rhythm fitted to it.
    fit : float
        Fraction of the band-passed, weighted shoulder acceleration the path explains
        (before a path that explains too little is held at 0).
    held_still : bool
        The path explained less than ``path_min_fit``: the shoulder is held at its start.
    excursion_held : bool
        The first path was implausible and was re-solved with the tight prior.
    """

    rhythm: ShoulderRhythm
    fit: float
    held_still: bool
    excursion_held: bool

    @property
    def mode(self) -> str:
        """``held still``, ``rhythm`` (the prior followed the rhythm) or ``smoother``."""
        return "held still" if self.held_still else "rhythm" if self.rhythm.used else "smoother"

    def why(self, settings: ShoulderSettings | None = None) -> str:
        """One line saying what set the path and why (``settings``: those it was found
        with, the defaults if not given)."""
        settings = settings or ShoulderSettings()
        explained = f"the path explains {100 * self.fit:.0f} % of the shoulder's acceleration"
        if self.held_still:
            return (f"held still: {explained} (at least {100 * settings.path_min_fit:.0f} % "
                    "needed), too little to tell movement from noise")
        if self.rhythm.used:
            return (f"rhythm: the upper arm's direction explains {100 * self.rhythm.fit:.0f} % "
                    f"of the shoulder's acceleration, and the path is held about it; {explained}")
        return f"smoother: {explained}"


def estimate_shoulder(arm: ArmSignals, levers: LeverArms | None = None,
                      settings: ShoulderSettings | None = None,
                      source: str = "recording", motion: SensorMotion | None = None,
                      origin: np.ndarray | None = None) -> ShoulderEstimate:
    """armtrack's shoulder displacement from its start position (see
    :class:`ShoulderEstimate`; the path is in m, world frame, (N, 3)).

    The smoother works at about 50 Hz (:mod:`armtrack.tracking.smoother_rate`): an ``arm``
    of 75 Hz or more is taken at :func:`at_smoother_rate` and the path interpolated back to
    its every row.  ``motion``, if given, is :func:`smoother_motion` of ``arm``'s sensors
    computed beforehand with the same ``settings``.  ``origin`` (3,) is the upper arm's axis
    in the static start (:func:`rhythm_origin`; taken from ``arm`` when not given, which
    needs its start).

    A path leaving ``MAX_PLAUSIBLE_EXCURSION`` (the humeral head does not travel that far
    from its rest position) means the accelerations carry an error the model does not
    explain, typically gravity leaking through an orientation error; the path is then
    solved again with a tight excursion prior and a warning is given.
    """
    settings = settings or ShoulderSettings()
    rows = len(arm.upper_acc)
    step = smoother_rate.smoother_step(arm.fs)
    if origin is None:
        origin = rhythm_origin(arm.upper_segment, arm.start)
    arm = at_smoother_rate(arm, motion)
    parts = shoulder_acceleration(arm, levers, settings, motion)
    target, weight = band_target(parts.acceleration, parts.weight, arm.fs, settings)
    rhythm = rhythm_sums(parts.acceleration, parts.weight, segment_axis(arm.upper_segment),
                         arm.fs, settings, band=(target, weight)).solve(settings)
    prior = None
    if rhythm.used:
        prior = rhythm_prior(arm.upper_segment, origin, rhythm)
    path = solve_path(parts.acceleration, parts.weight, parts.rest, arm.fs, arm.start, settings,
                      prior_mean=prior)
    peak = float(np.nanmax(np.linalg.norm(path, axis=1), initial=0.0))
    held = peak > MAX_PLAUSIBLE_EXCURSION
    if held:
        warnings.warn(implausible_message(source, peak), ArmtrackWarning, stacklevel=2)
        path = solve_path(parts.acceleration, parts.weight, parts.rest, arm.fs, arm.start,
                          tight_settings(settings), prior_mean=prior)
    energy = float(np.sum(weight * np.sum(target**2, axis=1)))
    fit = path_fit(path_misfit(path, target, weight, arm.fs, settings), energy)
    still = fit < settings.path_min_fit
    if still:
        path = np.zeros_like(path)
    return ShoulderEstimate(smoother_rate.at_recording_rate(path, step, rows), parts, rhythm,
                            excursion_held=held, fit=fit, held_still=still, step=step)


def tight_settings(settings: ShoulderSettings) -> ShoulderSettings:
    """``settings`` with the excursion prior held to :data:`FALLBACK_EXCURSION`."""
    return ShoulderSettings(**{**asdict(settings), "excursion": FALLBACK_EXCURSION})


def implausible_message(source: str, peak: float) -> str:
    """The warning for a path that left :data:`MAX_PLAUSIBLE_EXCURSION` (``peak``, m)."""
    return (f"{source}: shoulder estimate implausible (up to {100 * peak:.0f} cm); re-solved "
            f"with its excursion held to ~{100 * FALLBACK_EXCURSION:.0f} cm (check the "
            "orientation: accelerations look biased)")
