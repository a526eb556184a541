"""The paper's pipeline (zhou2008): its readings against independent formulas, and the
accuracy that keeps it near the paper's numbers (Zhou et al. 2008, Tables 2-5)."""

import warnings

import numpy as np
import numpy.testing as npt
import pytest

from armtrack.core.errors import ArmtrackWarning
from armtrack.tracking import kinematics, shoulder, zhou2008
from armtrack.tracking.pipeline import calibrate_lambda, track
from armtrack.validation.metrics import aligned_position_errors, rms
from tests.conftest import GEOMETRY

L_UA, L_FA = GEOMETRY.upper_arm_length, GEOMETRY.forearm_length
FS = 25.0


def _truth(session, joint):
    return session.truth[[f"{joint}_{a}" for a in "xyz"]].to_numpy()


def _per_axis_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2, axis=0)).mean())


def _track(session, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmtrackWarning)
        return track(session.imu, L_UA, L_FA, "zhou2008", **kw)


@pytest.fixture(scope="module")
def lam(sessions):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmtrackWarning)
        return calibrate_lambda(sessions("lambdacal", seed=3).imu, L_UA, L_FA)


def _held_rotation(fs=FS):
    """z rate: 2 s still, 1 s at 90 deg/s, then held still for 17 s; plus a 0.5 deg/s offset."""
    t = np.arange(int(20 * fs)) / fs
    rate = np.where((t >= 2) & (t < 3), np.deg2rad(90.0), 0.0)
    gyr = np.zeros((len(t), 3))
    gyr[:, 2] = rate + np.deg2rad(0.5)
    acc = np.tile([0.0, 0.0, 9.81], (len(t), 1))
    return t, gyr, acc


@pytest.mark.parametrize("reading, held_error_deg", [("rest-offset", 0.5), ("still-phases", 0.5)])
def test_drift_readings_keep_a_held_posture(reading, held_error_deg):
    t, gyr, acc = _held_rotation()
    rates = zhou2008.drift_free_rates(gyr, acc, FS, int(2 * FS), reading)
    angle = np.rad2deg(np.cumsum(rates[:, 2]) / FS)
    # the held 90 deg stays 90 deg to the end, the offset gone (integral of the rate, exactly)
    npt.assert_allclose(angle[-1], 90.0, atol=held_error_deg)


def test_literal_highpass_erases_the_held_posture():
    """Why the literal reading is rejected: a 0.05 Hz high-pass on the rates unwinds a held
    rotation within tens of seconds."""
    t, gyr, acc = _held_rotation()
    rates = zhou2008.drift_free_rates(gyr, acc, FS, int(2 * FS), "literal")
    angle = np.rad2deg(np.cumsum(rates[:, 2]) / FS)
    assert abs(angle[-1] - 90.0) > 20.0


def test_still_samples_find_the_pauses():
    t, gyr, acc = _held_rotation()
    still = zhou2008.still_samples(gyr, acc, FS, int(2 * FS))
    moving = (t >= 2) & (t < 3)
    assert not still[moving].any()
    assert still[t >= 3.5].all() and still[t < 1.8].all()


def _bump(fs=FS, bias=0.0):
    """A 10 cm displacement in 1 s (minimum jerk) between still phases, twice there and back,
    with an accelerometer bias (m/s^2); returns t, acceleration, displacement, still flags."""
    t = np.arange(int(12 * fs)) / fs
    x = np.zeros_like(t)
    for t0, sign in ((2.0, 1.0), (6.0, -1.0)):
        tau = np.clip(t - t0, 0.0, 1.0)
        x += sign * 0.10 * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    a = np.gradient(np.gradient(x, 1 / fs), 1 / fs)
    still = (np.abs(t - 2.5) > 0.6) & (np.abs(t - 6.5) > 0.6)
    pos = np.zeros((len(t), 3))
    pos[:, 0] = x
    acc = np.zeros((len(t), 3))
    acc[:, 0] = a + bias
    return t, acc, pos, still


@pytest.mark.parametrize("reading, tolerance", [("still-windows", 0.003),
                                                ("still-windows-highpass", 0.03)])
def test_windowed_double_integral_stays_on_the_displacement(reading, tolerance):
    t, acc, pos, still = _bump(bias=0.05)
    est = zhou2008.double_integral(acc, FS, still, reading)
    if reading == "still-windows-highpass":  # compared with the displacement filtered alike
        pos = zhou2008._drift_filter(pos, FS)
    npt.assert_array_less(np.abs(est - pos)[:, 0], tolerance)


def test_double_integral_from_the_start_drifts():
    """The rejected reading: a 0.05 m/s^2 bias integrated from the start is 3.6 m at 12 s."""
    t, acc, pos, still = _bump(bias=0.05)
    est = zhou2008.double_integral(acc, FS, still, "from-start")
    npt.assert_allclose(est[-1, 0] - pos[-1, 0], 0.5 * 0.05 * t[-1] ** 2, rtol=0.02)


@pytest.mark.parametrize("reading", ["still-windows", "still-windows-highpass"])
def test_noise_free_paper_terms_match_the_kinematics(sessions, reading):
    """With exact orientations and signals, II a_e - Pe is the shoulder path (eqs. 6-7) and
    Sb vanishes, to the sensors' lever arms (about 5 cm off the joints)."""
    s = sessions("shrugging", noise=0.0)
    up_q = s.truth[[f"upper_arm_q{c}" for c in "wxyz"]].to_numpy()
    fa_q = s.truth[[f"forearm_q{c}" for c in "wxyz"]].to_numpy()
    arm = shoulder.ArmSignals(
        up_q, fa_q, kinematics.segment_orientation(up_q, GEOMETRY.upper_arm_sensor.roll),
        kinematics.segment_orientation(fa_q, GEOMETRY.forearm_sensor.roll),
        s.imu.points["upper_arm"].acc, s.imu.points["forearm"].acc,
        s.imu.points["upper_arm"].gyr, s.imu.points["forearm"].gyr, FS, L_UA, L_FA, 50)
    terms = zhou2008.paper_terms(arm, reading)
    truth = _truth(s, "shoulder")
    if reading == "still-windows-highpass":
        truth = zhou2008._drift_filter(truth, FS)
    # the 8 cm lift to 1.5 cm RMS (3.5 cm at worst): the slow ends of a movement pass for
    # stillness, and the velocity is zeroed there
    for term, reference in ((terms.sa_without_shoulder, truth), (terms.sb, 0.0)):
        npt.assert_array_less(np.sqrt(np.mean((term - reference) ** 2, axis=0)), 0.015)
        npt.assert_array_less(np.abs(term - reference), 0.035)
    # and so Ps = II a_e - Pe - λ Sb stays near the truth for a modest λ
    ps = zhou2008.paper_shoulder(arm, [0.5, 0.5, 0.5], reading)
    npt.assert_array_less(np.abs(ps - (truth - truth[:50].mean(axis=0))), 0.035)


def test_lambda_fit_recovers_a_known_ratio():
    t = np.arange(1000) / FS
    drift_b = np.column_stack([0.01 * t**2, -0.02 * t**2 + 0.1 * t, 0.003 * t**3])
    lam_true = np.array([0.4, 1.5, -0.7])
    sa = drift_b * lam_true + 0.3
    fit = zhou2008.fit_lambda(sa, drift_b, FS, degree=3)
    npt.assert_allclose(fit.lam, lam_true, rtol=1e-6)
    npt.assert_array_less(fit.residual_rms, 1e-8)
    # the derivatives are the regression's: d/dt of a cubic exactly
    npt.assert_allclose(fit.sb_rate[10:-10, 2], 0.009 * t[10:-10] ** 2, rtol=1e-6)


def test_lambda_that_does_not_transfer_is_dropped():
    """x: Sa follows +0.5 Sb in the first half and -0.5 Sb (twice as large) in the second, so
    the whole-record slope (-0.3) predicts neither half: cross-validated, it is 0.  y keeps its
    ratio throughout and keeps its λ."""
    t = np.arange(1500) / FS
    first = t < t[750]
    wave = np.sin(2 * np.pi * 0.3 * t)
    sb = np.column_stack([np.where(first, 1.0, 2.0) * wave, np.cos(t), np.zeros_like(t)])
    sa = np.column_stack([np.where(first, 0.5, -0.5) * sb[:, 0], 0.8 * np.cos(t),
                          np.zeros_like(t)])
    npt.assert_allclose(zhou2008.fit_lambda(sa, sb, FS, cross_validate=False).lam[:2],
                        [-0.3, 0.8], atol=0.01)
    npt.assert_allclose(zhou2008.fit_lambda(sa, sb, FS).lam, [0.0, 0.8, 0.0], atol=1e-6)


def test_paper_reading_is_checked():
    with pytest.raises(ValueError, match="unknown integral reading"):
        zhou2008.PaperReading(integral="from-t1")


# Accuracy near the paper's numbers (the benchmark measures them over 5 seeds; these are one
# subject and seed, with tolerances at the paper x 2 targets of the issue, not orders looser)

def test_reaching_as_the_paper_ran_it(sessions):
    s = sessions("reaching")
    result = _track(s, shoulder_mode="fixed")  # "the shoulder joint was fixed"
    wrist = aligned_position_errors(result.wrist, _truth(s, "wrist"))["rms"]
    elbow = aligned_position_errors(result.elbow, _truth(s, "elbow"))["rms"]
    flexion = rms(np.rad2deg(result.elbow_flexion) - s.truth.elbow_flexion)
    assert wrist < 0.014 and elbow < 0.020 and flexion < 4.8


def test_forearm_rotation(sessions):
    s = sessions("rotation")
    result = _track(s, shoulder_mode="fixed")
    assert rms(np.rad2deg(result.forearm_rotation) - s.truth.forearm_rotation) < 9.7


def test_shrugging_with_lambda(sessions, lam):
    s = sessions("shrugging")
    result = _track(s, lambda_calibration=lam)
    truth = {j: _truth(s, j) for j in ("wrist", "elbow", "shoulder")}
    assert np.isfinite(result.shoulder).all()
    errors = {j: _per_axis_rms(getattr(result, j) - getattr(result, j).mean(axis=0),
                               truth[j] - truth[j].mean(axis=0)) for j in truth}
    assert errors["shoulder"] < 0.008 and errors["wrist"] < 0.014 and errors["elbow"] < 0.010
    # the estimator follows the ~8 cm lift: better than holding the shoulder
    fixed = _track(s, shoulder_mode="fixed")
    assert errors["shoulder"] < 0.6 * _per_axis_rms(fixed.shoulder, truth["shoulder"]
                                                    - truth["shoulder"].mean(axis=0))


@pytest.mark.parametrize("task, bound", [("reaching", 0.06), ("circle", 0.15)])
def test_lambda_everywhere_stays_in_centimetres(sessions, lam, task, bound):
    """With the shoulder still, the estimator adds error (lever arms, gravity leaking through
    tilt errors at the movement's own frequency), but bounded: centimetres (this subject:
    4 cm reaching, 11 cm over a 40-s circle), not the metres of integrals from the start."""
    s = sessions(task, duration=40.0 if task == "circle" else None)
    result = _track(s, lambda_calibration=lam)
    assert np.isfinite(result.shoulder).all()
    assert _per_axis_rms(result.shoulder, 0.0) < bound
