"""Shoulder translation: armtrack's smoother and the paper's λ estimator."""

import json
import warnings

import numpy as np
import numpy.testing as npt
import pytest

from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.tracking import lambda_calibration, shoulder, smoother_rate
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


FS = 25.0


def _oscillating_shoulder(seconds=20.0, period=2.1, lift=0.08):
    """A shoulder shrugging without pauses: its height (N,), m, and acceleration (N, 3)."""
    t = np.arange(0.0, seconds, 1.0 / FS)
    height = 0.5 * lift * (1.0 - np.cos(2.0 * np.pi * t / period))
    acceleration = np.zeros((len(t), 3))
    acceleration[:, 2] = 0.5 * lift * (2.0 * np.pi / period) ** 2 * np.cos(2.0 * np.pi * t / period)
    return t, height, acceleration


@pytest.mark.parametrize("moving, expected", [(True, 0.9), (False, 0.0)])
def test_rest_is_refused_where_the_integrated_acceleration_moves(moving, expected):
    """Mid-stroke of a continuous shrug the acceleration is small (the rest tests pass) but
    the speed is largest: the velocity check refuses those samples, and never refuses a
    still shoulder."""
    _, _, acceleration = _oscillating_shoulder()
    rng = np.random.default_rng(0)
    acceleration = (acceleration if moving else 0.0 * acceleration) + 0.03 * rng.standard_normal(
        acceleration.shape)
    weight = np.full(len(acceleration), 300.0)
    flags = shoulder.moving_shoulder(acceleration, weight, 300.0, FS, shoulder.ShoulderSettings())
    core = flags[50:-50]
    if moving:
        assert core.mean() > expected
    else:
        npt.assert_array_equal(core, False)


def test_rest_check_ignores_untrusted_acceleration():
    """With the arm turning (weights far below the still arm's), the lever arms' errors
    can fake a speed: the check does not refuse rests there."""
    _, _, acceleration = _oscillating_shoulder()
    weight = np.full(len(acceleration), 10.0)
    flags = shoulder.moving_shoulder(acceleration, weight, 300.0, FS, shoulder.ShoulderSettings())
    assert not flags.any()


@pytest.mark.parametrize("related", [True, False])
def test_rhythm_is_fitted_and_gated(related):
    """A shoulder that moves with the arm's direction is recovered from its acceleration;
    one that does not is not given a rhythm."""
    t, height, _ = _oscillating_shoulder()
    rng = np.random.default_rng(1)
    # the arm's direction swings by ~4 deg with the shrug (a lift of 8 cm)
    swing = np.deg2rad(4.0) * height / height.max()
    axis = np.column_stack([np.sin(swing), 0.3 * np.sin(swing), -np.cos(swing)])
    coupling = np.zeros((3, 3))
    coupling[0, 2] = 0.08 / np.sin(np.deg2rad(4.0))  # m per unit of the axis' x component
    path = (axis - axis[0]) @ coupling
    if not related:
        path = np.roll(path, 26, axis=0)  # out of phase with the arm
    acceleration = shoulder.second_difference(path, FS) + 0.02 * rng.standard_normal(path.shape)
    weight = np.full(len(t), 300.0)
    rhythm = shoulder.rhythm_sums(acceleration, weight, axis, FS).solve()
    assert rhythm.used == related
    if related:
        assert rhythm.fit > 0.9
        predicted = (axis - axis[0]) @ rhythm.coupling
        npt.assert_allclose(predicted[:, 2], path[:, 2], atol=0.005)
    else:
        assert rhythm.fit < 0.3


def test_rhythm_sums_add_up_over_windows():
    t, height, acceleration = _oscillating_shoulder(seconds=30.0)
    axis = np.column_stack([0.05 * height, np.zeros_like(t), -np.ones_like(t)])
    weight = np.linspace(100.0, 300.0, len(t))
    whole = shoulder.rhythm_sums(acceleration, weight, axis, FS)
    margin = int(4.0 * FS)
    parts = shoulder.RhythmSums.zero()
    for first in range(0, len(t), 200):
        rows = slice(first, min(first + 200, len(t)))
        context = slice(max(0, first - margin), min(len(t), rows.stop + margin))
        inner = slice(rows.start - context.start, rows.stop - context.start)
        parts = parts + shoulder.rhythm_sums(acceleration[context], weight[context],
                                             axis[context], FS, rows=inner)
    npt.assert_allclose(parts.gram, whole.gram, rtol=1e-9, atol=1e-12)
    npt.assert_allclose(parts.cross, whole.cross, rtol=1e-9, atol=1e-12)
    npt.assert_allclose(parts.energy, whole.energy, rtol=1e-9)


def test_continuous_shrugs_beat_a_fixed_shoulder():
    """Realistic profile, shrugs without pauses (no rest ties the path down): the
    smoother, its false rests refused and its prior following the shoulder rhythm, is
    well under a fixed shoulder (the benchmark's realistic shrugging row)."""
    from armtrack.simulate import Realism, simulate_task

    session = simulate_task("shrugging", fs=FS, seed=0, optical=False,
                            realism=Realism.realistic())
    truth = _shoulder_truth(session)
    ours = _track(session)
    fixed = _track(session, shoulder_mode="fixed")
    assert ours.info.shoulder_fits[0].mode == "rhythm"
    assert ours.info.shoulder_path_why.startswith("rhythm: the upper arm's direction explains")
    assert _per_axis_rms(ours.shoulder, truth) < 0.45 * _per_axis_rms(fixed.shoulder, truth)


def test_continuous_shrugs_at_100_hz_as_at_25_hz():
    """Shrugs without pauses (that effect alone): at 100 Hz the second differences of the
    levers' orientation jitter made the smoother's weights fall and its path shrink (0.30 cm
    on this session against 0.09 at 25 Hz); at its own rate of 50 Hz
    (:mod:`armtrack.tracking.smoother_rate`) it follows the shoulder as at 25 Hz (0.11)."""
    from armtrack.simulate import Realism, random_geometry, simulate_task

    geometry = random_geometry(np.random.default_rng(1002))
    errors = {}
    for fs in (25.0, 100.0):
        session = simulate_task("shrugging", geometry, fs=fs, seed=2, optical=False,
                                realism=Realism.only("continuous_shrugs"))
        lengths = session.info["measured_lengths_m"]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ArmtrackWarning)
            result = track(session.imu, lengths["upper_arm_length"], lengths["forearm_length"])
        errors[fs] = _per_axis_rms(result.shoulder, _shoulder_truth(session))
    assert errors[25.0] < 0.0012
    assert errors[100.0] < 0.0014, errors


@pytest.mark.parametrize("task", ["reaching", "rectangle"])
def test_a_path_that_explains_no_acceleration_is_held_still(task):
    """Realistic reaching and tracing: the shoulder's acceleration left after the rotation
    terms is mostly lever-arm error, and a path fitted to it explains little of it; the
    shoulder is then held at its start, no worse than a fixed one."""
    from armtrack.simulate import Realism, simulate_task

    session = simulate_task(task, fs=FS, seed=0, optical=False, realism=Realism.realistic())
    ours = _track(session)
    fit = ours.info.shoulder_fits[0]
    assert fit.held_still and fit.mode == "held still"
    assert fit.fit < 0.5 * shoulder.ShoulderSettings().path_min_fit
    npt.assert_array_equal(ours.shoulder, 0.0)
    # the notebook's figure says so, with the fraction and the limit
    assert ours.info.shoulder_path_why == (
        f"held still: the path explains {100 * fit.fit:.0f} % of the shoulder's acceleration "
        "(at least 50 % needed), too little to tell movement from noise")


def test_slow_part_is_a_drifting_error_not_the_movement():
    """The shoulder acceleration's slow part (removed before the fits) follows an error
    that drifts over tens of seconds and leaves a shrug's 0.5 Hz acceleration whole; rows
    with NaN are left out of the means."""
    fs = 25.0
    t = np.arange(int(60 * fs)) / fs
    movement = 0.3 * np.sin(2 * np.pi * 0.5 * t)
    error = 0.1 + 0.002 * t  # m/s^2: gravity through a slowly drifting tilt error
    x = np.column_stack([movement + error, -movement, np.zeros_like(t)])
    x[700:710] = np.nan
    slow = shoulder.slow_part(x, fs, shoulder.ShoulderSettings().slow_error_window)
    assert np.isnan(slow[700:710]).all()
    assert np.isfinite(np.delete(slow, range(700, 710), axis=0)).all()
    # away from the ends and from the gap (the means reach 4 S.D. = 6 s)
    inner = np.r_[int(10 * fs):int(20 * fs), int(36 * fs):int(50 * fs)]
    npt.assert_allclose(slow[inner, 0], error[inner], rtol=0, atol=2e-4)
    npt.assert_allclose((x - slow)[inner, 1], -movement[inner], rtol=0, atol=2e-4)


def _last_seconds_shoulder_error(realism, seed: int, seconds: float = 2.0) -> np.ndarray:
    """cm, the tracked shoulder's distance from the truth (both from their first rows)
    over the last ``seconds`` of the continuous shrugs of subject ``1000 + seed`` simulated
    with ``realism``."""
    from armtrack.simulate import random_geometry, simulate_task

    session = simulate_task("shrugging", random_geometry(np.random.default_rng(1000 + seed)),
                            fs=FS, seed=seed, optical=False, realism=realism)
    lengths = session.info["measured_lengths_m"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmtrackWarning)
        ours = track(session.imu, lengths["upper_arm_length"], lengths["forearm_length"])
    truth = _shoulder_truth(session)
    error = 100 * np.linalg.norm((ours.shoulder - ours.shoulder[0]) - (truth - truth[0]),
                                 axis=1)
    return error[-int(seconds * FS):]


def test_a_session_ending_mid_shrug_keeps_its_shoulder_at_the_end():
    """Realistic continuous shrugs that stop mid-movement (seed 4: the worst of the
    benchmark's ten): with the acceleration's slow error left in, the path bent away in the
    last seconds, where nothing holds it (last 2 s: 5.3 cm RMS, up to 13 cm); without it
    3.3 cm, up to 7.3 cm; with the slow part's means not extending the last row, 3.2 cm,
    up to 5.5 cm."""
    from armtrack.simulate import Realism

    last = _last_seconds_shoulder_error(Realism.realistic(), seed=4)
    assert np.sqrt(np.mean(last**2)) < 4.0
    assert last.max() < 6.5


def test_the_slow_part_does_not_extend_a_recording_stopped_mid_movement():
    """A 0.5 Hz oscillation (a shrug's acceleration) that stops mid-cycle has no slow part
    at either end: each mean is over the rows that exist (the end rows extended, it read
    0.098 of the oscillation's 0.3 as slow in the last 2 s; now 0.031, the one-sided mean of
    the last cycles)."""
    fs = 25.0
    t = np.arange(int(20 * fs)) / fs
    x = np.column_stack([0.3 * np.sin(2 * np.pi * 0.5 * t + 1.0), np.zeros_like(t),
                         np.zeros_like(t)])
    slow = shoulder.slow_part(x, fs, shoulder.ShoulderSettings().slow_error_window)
    ends = np.r_[:int(2 * fs), len(t) - int(2 * fs):len(t)]
    assert np.abs(slow[ends, 0]).max() < 0.045
    npt.assert_array_equal(slow[:, 1:], 0.0)


@pytest.mark.parametrize("seed", [0, 1])
def test_continuous_shrugs_stopped_mid_movement_keep_the_shoulder_to_the_end(seed):
    """Continuous shrugs that stop mid-movement, sensors otherwise ideal (the two effects
    alone; seeds 0 and 1 were the worst of six): in the last 2 s the shoulder stays within
    0.63 and 0.35 cm RMS of the truth (0.84 and 0.92 cm at most), where extending the
    acceleration's last row into its slow part bent the path 2.47 and 1.38 cm away (up to
    6.4 cm)."""
    from armtrack.simulate import Realism

    last = _last_seconds_shoulder_error(
        Realism(continuous_shrugs=True, end_mid_movement=True), seed=seed)
    assert np.sqrt(np.mean(last**2)) < 0.9
    assert last.max() < 1.5


@pytest.mark.parametrize("fs", [25.0, 100.0, 150.0])
def test_the_smoother_rate_forces_of_the_motion_are_those_taken_again(fs):
    """``smoother_motion`` takes the forces and rates to the smoother's rate once;
    ``at_smoother_rate`` of the same sensors reuses them: the same arrays as taking them
    again from the recording-rate ones."""
    rng = np.random.default_rng(int(fs))
    rows = int(4 * fs)
    quats = rng.standard_normal((4, rows, 4))
    quats /= np.linalg.norm(quats, axis=2, keepdims=True)
    acc, gyr = rng.standard_normal((2, rows, 3)), rng.standard_normal((2, rows, 3))
    arm = shoulder.ArmSignals(quats[0], quats[1], quats[2], quats[3], acc[0], acc[1], gyr[0],
                              gyr[1], fs, L_UA, L_FA, int(fs))
    motion = shoulder.smoother_motion(quats[0], quats[1], acc[0], acc[1], gyr[0], gyr[1], fs,
                                      int(fs))
    assert (motion.forces is None) == (fs < 75.0)  # a step of 1: nothing taken
    reused, again = shoulder.at_smoother_rate(arm, motion), shoulder.at_smoother_rate(arm)
    for name in ("upper_acc", "fore_acc", "upper_gyr", "fore_gyr", "upper_sensor",
                 "fore_segment"):
        npt.assert_array_equal(getattr(reused, name), getattr(again, name), err_msg=name)
    assert reused.fs == again.fs == fs / smoother_rate.smoother_step(fs)
    if motion.forces is not None:  # taken once, not again
        assert reused.fore_gyr is motion.forces.fore_gyr
