"""The paper's pipeline (Zhou et al. 2008): strapdown orientation and the λ shoulder estimator.

Zhou H, Stone T, Hu H, Harris N (2008). Use of multiple wearable inertial sensors in upper
limb motion tracking. Medical Engineering & Physics 30:123-133.  The structure is the
paper's: strapdown integration of the rates (eq. 2), eqs. (4)-(5) for the elbow and wrist in a
shoulder-originated frame, and eqs. (6)-(9) for the shoulder.  Two places cannot be read
literally and still give the paper's numbers; the readings below are the ones that can, and
the rejected ones are kept (``reading=``) so that the benchmark can compare them.  Errors are
per-axis RMS over 5 seeds at 25 Hz on the idealised simulator (``make bench``, section
"zhou2008: readings of the paper"), each reading alone with the rest as chosen.

The gyroscope's 0.05 Hz high-pass "to reduce the internal drift"
    ``literal``: a 0.05 Hz high-pass on the rates.  It removes the offset but also every held
    posture (a held rotation is a rate whose integral is not zero): reaching flexion 36°,
    circle wrist 12.8 cm with the shoulder fixed.  Rejected.
    ``rest-offset`` (chosen): the drift removed is what a high-pass converges to on a still
    sensor, the rate it reports at rest, measured over the static start and subtracted.
    Reaching flexion 1.4°, circle wrist 0.26 cm with the shoulder fixed.
    ``still-phases``: the offset re-measured in every still phase and interpolated between
    them.  Slow movement passes for stillness and is erased: circle wrist 0.87 cm and
    flexion 5.1°, and no better than ``rest-offset`` with a drifting bias.  Rejected.

The double integrals of eqs. (6)-(7), "between two instants t1 and t2"
    ``from-start``: ``t1`` is the start of the recording.  Velocity errors integrate without
    bound: shrug shoulder 75 cm, reaching wrist with the estimator 1.8 m (the previous
    implementation: tens of metres over 40 s).  Rejected.
    ``still-windows``: each sensor's acceleration is integrated only over its windows of
    movement, from a still moment (zero velocity) to the next, the velocity corrected
    linearly so that it is zero again where the window ends still.  Bounded between still
    moments (shrug shoulder 0.39 cm), but a window that ends mid-movement, or a long one
    without pause, still drifts (reaching wrist with the estimator 9.7 cm; realistic
    sessions metres).  Rejected alone.
    ``still-windows-highpass`` (chosen): the same, and the paper's 0.05 Hz high-pass
    (zero-phase) applied to the integrated velocity and displacement, where the drift is, and
    to ``Pe`` and ``Dw`` alike so that the terms stay comparable.  Shrug shoulder 0.61 cm,
    reaching wrist with the estimator 3.0 cm, bounded on every task and profile.

Eqs. (8)-(9), as read here
    ``Sa = II a_e - Pe - Ps`` and ``Sb = II a_w - II a_e - Dw``, where ``II`` is the windowed
    double integral above, ``a_e`` / ``a_w`` the free accelerations (world frame) of the
    upper-arm (near the elbow) and forearm (near the wrist) sensors, ``Pe`` the displacement
    of the elbow by the upper arm's rotation (eq. 4, from its start value) and ``Dw`` that of
    the wrist by the forearm's rotation about the elbow.  With perfect data ``Sb`` vanishes;
    in practice it carries the errors both sensors share.  The KKT condition of eq. (9),
    ``dSa/dt = λ dSb/dt`` with λ diagonal, holds while ``dPs/dt`` is constant; on a
    calibration recording with the shoulder still (``Ps = 0``) λ is fitted per axis by least
    squares, the derivatives taken by local polynomial regression (cubic, 1 s windows), and
    kept on an axis only where λ from one half of the calibration predicts the other half
    better than λ = 0 (cross-validated: without it, realistic circle wrist 49 cm, with it 24).
    While the shoulder moves, ``Ps`` is the value that makes ``L = Sa - λ Sb`` vanish:
    ``Ps = II a_e - Pe - λ Sb``.

Where the paper applies it
    The paper held the shoulder fixed in the reaching test ("the shoulder joint was fixed
    without moving") and gives wrist and elbow in the shoulder-originated frame for reaching,
    rotation and the designed paths; the estimator is exercised by the shrugging test
    (Table 4).  With the shoulder still, the estimator can only add error (the sensors sit
    off the joints and their tilt errors leak gravity into ``II a``), so the benchmark
    reports both that protocol and the estimator applied everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armtrack.core.signals import (
    PAPER_ACC_LOWPASS_HZ,
    PAPER_GYR_HIGHPASS_HZ,
    highpass,
    lowpass,
    nan_runs,
)
from armtrack.tracking import orientation
from armtrack.tracking.kinematics import segment_axis
from armtrack.tracking.shoulder import ArmSignals, free_acceleration

#: the paper's tests in which the shoulder moved and its estimator was applied (Table 4);
#: elsewhere it gives positions in the shoulder-originated frame
SHOULDER_ESTIMATOR_TASKS = ("shrugging",)
MIN_REPETITIONS = 10
#: RMS of armtrack's shoulder displacement above which a λ calibration is refused, m: a
#: still shoulder gives <= 0.25 cm (realistic simulated sessions, with brief excursions of the
#: estimate to 4 cm), a shrug >= 1.1 cm
MAX_CALIBRATION_SHOULDER_MOTION = 0.008

GYRO_READINGS = ("rest-offset", "literal", "still-phases")
INTEGRAL_READINGS = ("still-windows-highpass", "still-windows", "from-start")
DEFAULT_GYRO_READING = GYRO_READINGS[0]
DEFAULT_INTEGRAL_READING = INTEGRAL_READINGS[0]


@dataclass(frozen=True)
class PaperReading:
    """How the two ambiguous steps of the paper are read (module docstring).

    Attributes
    ----------
    gyro : str
        One of :data:`GYRO_READINGS`.
    integral : str
        One of :data:`INTEGRAL_READINGS`.
    """

    gyro: str = DEFAULT_GYRO_READING
    integral: str = DEFAULT_INTEGRAL_READING

    def __post_init__(self):
        if self.gyro not in GYRO_READINGS:
            raise ValueError(f"unknown gyroscope reading {self.gyro!r} "
                             f"(known: {', '.join(GYRO_READINGS)})")
        if self.integral not in INTEGRAL_READINGS:
            raise ValueError(f"unknown integral reading {self.integral!r} "
                             f"(known: {', '.join(INTEGRAL_READINGS)})")

#: a sensor is still where its bias-free rate stays below this (rad/s) ...
STILL_RATE = np.deg2rad(2.5)
#: ... and its specific force varies by less than this about its local mean (m/s^2) ...
STILL_ACC_DEVIATION = 0.2
#: ... for at least this long (s); both averaged over the same span
STILL_SPAN = 0.2
#: local polynomial regression of the KKT derivatives: window, s
LAMBDA_DERIVATIVE_WINDOW = 1.0


def still_samples(gyr: np.ndarray, acc: np.ndarray, fs: float, start: int) -> np.ndarray:
    """Samples where one sensor is still, (N,) bool.

    Parameters
    ----------
    gyr, acc : ndarray (N, 3)
        Rates (rad/s) and specific force (m/s^2), sensor frame.
    fs : float
        Hz.
    start : int
        Samples in the static start window (still by definition; its mean rate is the
        offset removed before the test).
    """
    from scipy.ndimage import minimum_filter1d, uniform_filter1d

    span = max(3, int(round(STILL_SPAN * fs)))
    # the paper's 10 Hz low-pass first: the test then sees the same noise at any rate
    acc = lowpass(acc, fs, PAPER_ACC_LOWPASS_HZ)
    offset = np.mean(gyr[:start], axis=0) if start > 0 else np.zeros(3)
    rate = np.linalg.norm(uniform_filter1d(gyr - offset, span, axis=0), axis=1)
    wobble = np.linalg.norm(acc - uniform_filter1d(acc, span, axis=0), axis=1)
    still = (rate < STILL_RATE) & (uniform_filter1d(wobble, span) < STILL_ACC_DEVIATION)
    still[:start] = True
    return minimum_filter1d(still.astype(np.uint8), span).astype(bool)


def drift_free_rates(gyr: np.ndarray, acc: np.ndarray, fs: float, start: int,
                     reading: str = DEFAULT_GYRO_READING) -> np.ndarray:
    """The rates with the gyroscope's drift removed, as the paper's 0.05 Hz filter is read.

    Parameters
    ----------
    gyr, acc : ndarray (N, 3)
        rad/s and m/s^2, sensor frame.
    fs : float
        Hz.
    start : int
        Samples in the static start window.
    reading : {"rest-offset", "literal", "still-phases"}
        See the module docstring.

    Returns
    -------
    ndarray (N, 3)
        rad/s.
    """
    if reading == "literal":
        return highpass(gyr, fs, PAPER_GYR_HIGHPASS_HZ)
    if reading == "rest-offset":
        return gyr - np.mean(gyr[:max(start, 1)], axis=0)
    if reading == "still-phases":
        still = still_samples(gyr, acc, fs, start)
        runs = nan_runs(still)
        centres = np.array([0.5 * (a + b - 1) for a, b in runs])
        offsets = np.array([gyr[a:b].mean(axis=0) for a, b in runs])
        k = np.arange(len(gyr))
        return gyr - np.column_stack([np.interp(k, centres, offsets[:, i]) for i in range(3)])
    raise ValueError(f"unknown gyroscope reading {reading!r} (known: {', '.join(GYRO_READINGS)})")


def paper_orientation(acc: np.ndarray, gyr: np.ndarray, mag: np.ndarray | None, fs: float,
                      start: int, reading: str = DEFAULT_GYRO_READING) -> np.ndarray:
    """The paper's orientation of one IMU: strapdown of the drift-free rates (eq. 2).

    The initial orientation comes from the low-passed (10 Hz) specific force, and the
    magnetometer where there is one, over the static start.

    Parameters
    ----------
    acc, gyr, mag : ndarray (N, 3)
        m/s^2, rad/s, uT (``mag`` may be None), sensor frame.
    fs : float
        Hz.
    start : int
        Samples in the static start window.
    reading : str
        How the 0.05 Hz high-pass is read (:data:`GYRO_READINGS`).

    Returns
    -------
    ndarray (N, 4)
        ``world_from_sensor`` quaternions (w, x, y, z).
    """
    acc_f = lowpass(acc, fs, PAPER_ACC_LOWPASS_HZ)
    initial = orientation.initial_orientation(acc_f[:start], None if mag is None else mag[:start])
    return orientation.strapdown(drift_free_rates(gyr, acc, fs, start, reading), fs, initial,
                                 rule="paper")


def _cumulative_trapezoid(x: np.ndarray, fs: float) -> np.ndarray:
    """Running trapezoidal integral along axis 0 from 0 at the first sample."""
    from scipy.integrate import cumulative_trapezoid

    return cumulative_trapezoid(x, dx=1.0 / fs, axis=0, initial=0)


def windowed_velocity(a: np.ndarray, fs: float, still: np.ndarray) -> np.ndarray:
    """Velocity (m/s, (N, 3)) from acceleration integrated over each window of movement.

    Zero where the sensor is still; in a window that ends still the velocity error is
    removed linearly so that it returns to zero there.
    """
    v = np.zeros_like(a)
    n = len(a)
    for first, stop in nan_runs(~still):
        lo, hi = max(first - 1, 0), min(stop, n - 1)  # from the last still sample to the next
        window = _cumulative_trapezoid(a[lo:hi + 1], fs)
        if still[hi]:
            window -= np.linspace(0.0, 1.0, len(window))[:, None] * window[-1]
        v[lo:hi + 1] = window
    return v


def double_integral(a: np.ndarray, fs: float, still: np.ndarray,
                    reading: str = DEFAULT_INTEGRAL_READING) -> np.ndarray:
    """``II a`` of eqs. (6)-(7): displacement (m, (N, 3)) from free acceleration (m/s^2).

    Parameters
    ----------
    a : ndarray (N, 3)
        World frame.
    fs : float
        Hz.
    still : ndarray (N,) bool
        The sensor's still samples (:func:`still_samples`).
    reading : str
        One of :data:`INTEGRAL_READINGS` (module docstring).
    """
    if reading == "from-start":
        return _cumulative_trapezoid(_cumulative_trapezoid(a, fs), fs)
    v = windowed_velocity(a, fs, still)
    if reading == "still-windows":
        return _cumulative_trapezoid(v, fs)
    if reading == "still-windows-highpass":
        return _drift_filter(_cumulative_trapezoid(_drift_filter(v, fs), fs), fs)
    raise ValueError(f"unknown integral reading {reading!r} "
                     f"(known: {', '.join(INTEGRAL_READINGS)})")


def _drift_filter(x: np.ndarray, fs: float) -> np.ndarray:
    """The paper's 0.05 Hz drift filter, zero-phase, where the record is long enough."""
    return highpass(x, fs, PAPER_GYR_HIGHPASS_HZ) if len(x) > 3 else x


@dataclass
class PaperTerms:
    """The terms of eqs. (6)-(8), each (N, 3), m, world frame.

    Attributes
    ----------
    sa_without_shoulder : ndarray
        ``II a_e - Pe`` (``Sa`` with ``Ps`` left out).
    sb : ndarray
        ``II a_w - II a_e - Dw``.
    elbow_sensor_displacement : ndarray
        ``II a_e``.
    """

    sa_without_shoulder: np.ndarray
    sb: np.ndarray
    elbow_sensor_displacement: np.ndarray


def paper_terms(arm: ArmSignals, reading: str = DEFAULT_INTEGRAL_READING) -> PaperTerms:
    """``Sa`` (without ``Ps``), ``Sb`` and ``II a_e`` of one recording.

    The accelerations are low-passed at 10 Hz (the paper's filter) before integration; each
    sensor is integrated over its own windows of movement (:func:`still_samples`).
    """
    terms = []
    for quat, acc, gyr in ((arm.upper_sensor, arm.upper_acc, arm.upper_gyr),
                           (arm.fore_sensor, arm.fore_acc, arm.fore_gyr)):
        a = lowpass(free_acceleration(quat, acc, arm.start), arm.fs, PAPER_ACC_LOWPASS_HZ)
        still = still_samples(gyr, acc, arm.fs, arm.start)
        terms.append(double_integral(a, arm.fs, still, reading))
    ii_e, ii_w = terms
    elbow = arm.upper_arm_length * segment_axis(arm.upper_segment)
    forearm = arm.forearm_length * segment_axis(arm.fore_segment)
    pe = elbow - elbow[:arm.start].mean(axis=0)
    dw = forearm - forearm[:arm.start].mean(axis=0)
    if reading == "still-windows-highpass":
        pe, dw = _drift_filter(pe, arm.fs), _drift_filter(dw, arm.fs)
    return PaperTerms(ii_e - pe, ii_w - ii_e - dw, ii_e)


def count_repetitions(flexion: np.ndarray, fs: float, prominence: float = np.deg2rad(20)) -> int:
    """Movement repetitions: peaks of elbow flexion (rad, (N,)) of at least ``prominence``."""
    from scipy.signal import find_peaks

    peaks, _ = find_peaks(np.nan_to_num(flexion), prominence=prominence,
                          distance=max(1, int(0.5 * fs)))
    return len(peaks)


@dataclass
class LambdaFit:
    """λ of eq. (9) and how well it holds on the calibration.

    Attributes
    ----------
    lam : ndarray (3,)
        ``[λ11, λ22, λ33]``, dimensionless.
    residual_rms : ndarray (3,)
        RMS of ``dSa/dt - λ dSb/dt`` per axis, m/s.
    sa_rate, sb_rate : ndarray (N, 3)
        The regression's derivatives, m/s (what notebook 02 plots).
    """

    lam: np.ndarray
    residual_rms: np.ndarray
    sa_rate: np.ndarray
    sb_rate: np.ndarray


def fit_lambda(sa: np.ndarray, sb: np.ndarray, fs: float, degree: int = 3, *,
               cross_validate: bool = True) -> LambdaFit:
    """λ per axis from the KKT condition ``dSa/dt = λ dSb/dt`` on a still-shoulder recording.

    Parameters
    ----------
    sa, sb : ndarray (N, 3)
        ``Sa`` (with ``Ps = 0``) and ``Sb``, m.
    fs : float
        Hz.
    degree : int
        Degree of the local polynomial regression (Savitzky-Golay) giving the derivatives.
    cross_validate : bool
        Keep an axis's λ only where λ fitted on one half of the recording predicts the other
        half's ``dSa/dt`` better than λ = 0 (else 0: ``Sb`` says nothing about that axis).
    """
    from scipy.signal import savgol_filter

    window = max(int(round(LAMBDA_DERIVATIVE_WINDOW * fs)), degree + 2)
    window = min(window + (window % 2 == 0), len(sa) - (len(sa) % 2 == 0))  # odd, fits
    sa_rate = savgol_filter(sa, window, degree, deriv=1, delta=1.0 / fs, axis=0)
    sb_rate = savgol_filter(sb, window, degree, deriv=1, delta=1.0 / fs, axis=0)
    lam = _slope(sa_rate, sb_rate)
    if cross_validate:
        # an axis keeps its λ only if λ from one half of the calibration predicts the other
        # half's dSa/dt better than λ = 0 does (a slope fitted to noise transfers as noise)
        half = len(sa_rate) // 2
        parts = [slice(0, half), slice(half, None)]
        predicts = np.zeros(3)
        for fit_part, test_part in (parts, parts[::-1]):
            lam_half = _slope(sa_rate[fit_part], sb_rate[fit_part])
            with_lam = np.mean((sa_rate[test_part] - lam_half * sb_rate[test_part]) ** 2, axis=0)
            predicts += np.mean(sa_rate[test_part] ** 2, axis=0) - with_lam
        lam = np.where(predicts > 0, lam, 0.0)
    residual = np.sqrt(np.mean((sa_rate - lam * sb_rate) ** 2, axis=0))
    return LambdaFit(lam, residual, sa_rate, sb_rate)


def _slope(sa_rate: np.ndarray, sb_rate: np.ndarray) -> np.ndarray:
    """Least-squares slope through the origin per axis, (3,)."""
    power = np.sum(sb_rate**2, axis=0)
    return np.divide(np.sum(sa_rate * sb_rate, axis=0), power, out=np.zeros(3),
                     where=power > 0)


def paper_shoulder(arm: ArmSignals, lam, reading: str = DEFAULT_INTEGRAL_READING) -> np.ndarray:
    """The paper's shoulder displacement ``Ps = II a_e - Pe - λ Sb`` (N, 3), m, world frame,
    from the shoulder's place over the static start (the origin of eqs. 4-5)."""
    terms = paper_terms(arm, reading)
    ps = terms.sa_without_shoulder - np.asarray(lam, dtype=float) * terms.sb
    return ps - ps[:max(arm.start, 1)].mean(axis=0)
