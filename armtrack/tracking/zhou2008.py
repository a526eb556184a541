"""The paper's shoulder estimator (Zhou et al. 2008, eqs. 6-9) and its λ calibration.

zhou2008 (paper eqs. 6-9), as read here
    ``Sa = II a_e - Pe - Ps`` and ``Sb = II a_w - II a_e - Dw``, where ``II`` is the double
    integral from the static start (zero velocity), ``a_e`` / ``a_w`` are the free
    accelerations of the upper-arm (near the elbow) and forearm (near the wrist) sensors,
    ``Pe`` is the displacement of the elbow by the upper arm's rotation (eq. 4, from its start
    value) and ``Dw`` the displacement of the wrist by the forearm's rotation about the elbow.
    With perfect data both vanish; in practice both drift.  The KKT condition of eq. (9),
    ``dSa/dt = λ dSb/dt`` with λ diagonal, is read as: the drift of ``Sa`` is proportional,
    axis by axis, to the drift of ``Sb``.  λ is fitted on a calibration recording with the
    shoulder still (``Ps = 0``) by polynomial regression: ``Sa`` and ``Sb`` of each axis are
    fitted with polynomials in time and ``λ_ii`` is the least-squares ratio of their
    derivatives.  While the shoulder moves, ``Ps`` is the value that makes ``L = Sa - λ Sb``
    vanish (its minimum magnitude): ``Ps = II a_e - Pe - λ Sb``.
"""

from __future__ import annotations

import numpy as np

from armtrack.tracking.kinematics import segment_axis
from armtrack.tracking.shoulder import ArmSignals, free_acceleration

MIN_REPETITIONS = 10
MAX_CALIBRATION_SHOULDER_MOTION = 0.02  # m


def _double_integral(a: np.ndarray, fs: float) -> np.ndarray:
    """Double integral from rest (trapezoidal), (N, 3)."""
    dt = 1.0 / fs
    v = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (a[1:] + a[:-1]) * dt, axis=0)])
    return np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (v[1:] + v[:-1]) * dt, axis=0)])


def paper_terms(arm: ArmSignals) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(II a_e - Pe, Sb, II a_e)`` of the paper with ``Ps`` left out, each (N, 3), m.

    The accelerations are low-passed at 10 Hz (the paper's filter) before integration.
    """
    from armtrack.core.signals import PAPER_ACC_LOWPASS_HZ, lowpass

    a_e = lowpass(free_acceleration(arm.upper_sensor, arm.upper_acc, arm.start), arm.fs,
                  PAPER_ACC_LOWPASS_HZ)
    a_w = lowpass(free_acceleration(arm.fore_sensor, arm.fore_acc, arm.start), arm.fs,
                  PAPER_ACC_LOWPASS_HZ)
    elbow = arm.upper_arm_length * segment_axis(arm.upper_segment)
    forearm = arm.forearm_length * segment_axis(arm.fore_segment)
    pe = elbow - elbow[:arm.start].mean(axis=0)
    dw = forearm - forearm[:arm.start].mean(axis=0)
    ii_e, ii_w = _double_integral(a_e, arm.fs), _double_integral(a_w, arm.fs)
    return ii_e - pe, ii_w - ii_e - dw, ii_e


def count_repetitions(flexion: np.ndarray, fs: float, prominence: float = np.deg2rad(20)) -> int:
    """Movement repetitions: peaks of elbow flexion (rad, (N,)) of at least ``prominence``."""
    from scipy.signal import find_peaks

    peaks, _ = find_peaks(np.nan_to_num(flexion), prominence=prominence,
                          distance=max(1, int(0.5 * fs)))
    return len(peaks)


def fit_lambda(sa: np.ndarray, sb: np.ndarray, fs: float, degree: int = 3):
    """λ per axis from polynomial fits of ``Sa(t)`` and ``Sb(t)`` (the KKT condition).

    Returns ``(lam (3,), residual_rms (3,))``.
    """
    t = np.arange(len(sa)) / fs
    scale = max(t[-1], 1e-9)
    lam, residual = np.zeros(3), np.zeros(3)
    for axis in range(3):
        ca = np.polynomial.polynomial.polyfit(t / scale, sa[:, axis], degree)
        cb = np.polynomial.polynomial.polyfit(t / scale, sb[:, axis], degree)
        da = np.polynomial.polynomial.polyval(t / scale, np.polynomial.polynomial.polyder(ca))
        db = np.polynomial.polynomial.polyval(t / scale, np.polynomial.polynomial.polyder(cb))
        denominator = float(db @ db)
        lam[axis] = float(da @ db) / denominator if denominator > 0 else 0.0
        residual[axis] = float(np.sqrt(np.mean((da - lam[axis] * db) ** 2))) / scale
    return lam, residual


def paper_shoulder(arm: ArmSignals, lam) -> np.ndarray:
    """The paper's shoulder displacement ``Ps = II a_e - Pe - λ Sb`` (N, 3), m."""
    sa_without_ps, sb, _ = paper_terms(arm)
    return sa_without_ps - np.asarray(lam, dtype=float) * sb
