"""Shoulder translation: armtrack's smoother and the paper's λ estimator."""

import json
import warnings

import numpy as np
import numpy.testing as npt
import pytest

from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.tracking import lambda_calibration, shoulder
from armtrack.tracking.pipeline import calibrate_lambda, track
from tests.conftest import GEOMETRY
from tests.tracking.streaming_shoulder import StreamingShoulder

L_UA, L_FA = GEOMETRY.upper_arm_length, GEOMETRY.forearm_length


def _shoulder_truth(session):
    return session.truth[["shoulder_x", "shoulder_y", "shoulder_z"]].to_numpy()


def _per_axis_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2, axis=0)).mean())


def _track(session, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmtrackWarning)
        return track(session.imu, L_UA, L_FA, **kw)


def test_shrug_is_recovered_and_beats_a_fixed_shoulder(sessions):
    s = sessions("shrugging")
    truth = _shoulder_truth(s)
    ours = _track(s)
    fixed = _track(s, shoulder_mode="fixed")
    npt.assert_allclose(fixed.shoulder, 0.0, rtol=1e-05, atol=1e-08)
    assert _per_axis_rms(ours.shoulder, truth) < 0.6 * _per_axis_rms(fixed.shoulder, truth)
    assert 0.06 < ours.shoulder[:, 2].max() < 0.10  # the ~8 cm lift, upwards
    # the wrist follows the shoulder
    wrist_truth = s.truth[["wrist_x", "wrist_y", "wrist_z"]].to_numpy()
    assert _per_axis_rms(ours.wrist, wrist_truth) < _per_axis_rms(fixed.wrist, wrist_truth)


def test_still_shoulder_stays_put_while_the_arm_reaches(sessions):
    s = sessions("reaching")
    ours = _track(s)
    npt.assert_array_less(np.abs(ours.shoulder), 0.01)


def test_lambda_calibration_round_trip_and_checks(sessions, tmp_path):
    cal = sessions("lambdacal", seed=3)
    lam = calibrate_lambda(cal.imu, L_UA, L_FA)
    assert lam.repetitions >= 15 and len(lam.lam) == 3 and np.all(np.isfinite(lam.lam))
    path = lam.save(tmp_path / "lambda.json")
    loaded = lambda_calibration.LambdaCalibration.load(path)
    assert loaded.lam == lam.lam and loaded.degree == 3
    data = json.loads(path.read_text())
    assert {"source", "residual_rms", "created", "sampling_frequency"} <= set(data)
    with pytest.raises(ArmtrackError, match="not overwritten"):
        lam.save(path)
    # used by the paper's estimator; refused for another rate or subject
    s = sessions("shrugging")
    result = _track(s, method="zhou2008", lambda_calibration=loaded)
    assert result.info.shoulder == "lambda" and np.isfinite(result.shoulder).all()
    other_rate = lambda_calibration.LambdaCalibration(**{**data, "sampling_frequency": 100.0})
    with pytest.raises(ArmtrackError, match="made at 100 Hz"):
        _track(s, method="zhou2008", lambda_calibration=other_rate)
    s.imu.subject = "07"
    other_subject = lambda_calibration.LambdaCalibration(**{**data, "subject": "01"})
    with pytest.raises(ArmtrackError, match="for sub-01"):
        _track(s, method="zhou2008", lambda_calibration=other_subject)
    s.imu.subject = None
    with pytest.raises(ArmtrackError, match="needs a λ calibration"):
        _track(s, method="zhou2008")


def test_calibration_recordings_are_vetted(sessions):
    with pytest.raises(ArmtrackError, match="shoulder moved"):
        calibrate_lambda(sessions("shrugging").imu, L_UA, L_FA, min_repetitions=0)
    with pytest.raises(ArmtrackError, match="repetitions found"):
        calibrate_lambda(sessions("reaching").imu, L_UA, L_FA)
    still = sessions("rotation")  # elbow held at 90 deg: no flexion repetitions
    with pytest.raises(ArmtrackError, match="no movement|repetitions found"):
        calibrate_lambda(still.imu, L_UA, L_FA)


def test_streaming_shoulder_matches_batch(sessions):
    s = sessions("shrugging")
    result = _track(s)
    points = s.imu.points
    arm = shoulder.ArmSignals(
        *[None] * 2, result.upper_arm, result.forearm, points["upper_arm"].acc,
        points["forearm"].acc, points["upper_arm"].gyr, points["forearm"].gyr, 25.0, L_UA, L_FA,
        50)
    from armtrack.tracking import orientation

    arm.upper_sensor, arm.fore_sensor = orientation.vqf_orientations(
        [(p.gyr, p.acc, p.mag) for p in (points["upper_arm"], points["forearm"])], 25.0)
    parts = shoulder.shoulder_acceleration(arm)
    batch = shoulder.solve_path(parts.acceleration, parts.weight, parts.rest, 25.0, 50)
    stream = StreamingShoulder(25.0, 50, lag=1.0, window=8.0)
    out = []
    for i in range(0, len(batch), 13):
        sl = slice(i, i + 13)
        out.append(stream.update(parts.acceleration[sl], parts.weight[sl],
                                 parts.rest[sl]))
    out.append(stream.finish())
    streamed = np.vstack(out)
    assert streamed.shape == batch.shape
    assert np.sqrt(np.mean((streamed - batch) ** 2)) < 0.005


def test_long_intermittent_session_stays_bounded():
    from armtrack.simulate import simulate_task

    s = simulate_task("intermittent", GEOMETRY, seed=5, optical=False, duration=180.0)
    result = _track(s)
    err = np.linalg.norm(result.shoulder - _shoulder_truth(s), axis=1)
    t = s.truth.time.to_numpy()
    npt.assert_array_less(err, 0.04)
    slope = np.polyfit(t / 60.0, err, 1)[0]  # m per minute
    assert abs(slope) < 0.005
