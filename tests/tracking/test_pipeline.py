"""Tracking core on simulated sessions, against the simulator's truth."""

import warnings

import numpy as np
import numpy.testing as npt
import pytest

from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.core.rotations import from_rotation, quat_from_rotvec, quat_multiply, to_rotation
from armtrack.tracking import calibration, kinematics, orientation
from armtrack.tracking.pipeline import track
from armtrack.validation.metrics import aligned_position_errors, rms
from tests.conftest import GEOMETRY

L_UA, L_FA = GEOMETRY.upper_arm_length, GEOMETRY.forearm_length


def _truth(session, joint):
    return session.truth[[f"{joint}_{a}" for a in "xyz"]].to_numpy()


def _quiet_track(session, method="armtrack", **kw):
    if method == "zhou2008":
        kw.setdefault("shoulder_mode", "fixed")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmtrackWarning)
        return track(session.imu, L_UA, L_FA, method=method, **kw)


@pytest.mark.parametrize("task", ["reaching", "rotation", "circle"])
def test_noise_free_tracking_is_exact(sessions, task):
    s = sessions(task, noise=0.0, duration=30.0 if task == "circle" else None)
    result = _quiet_track(s)
    # no alignment: positions are in world axes from the start shoulder
    npt.assert_array_less(np.abs(result.wrist - _truth(s, 'wrist')), 0.004)
    npt.assert_array_less(np.abs(result.elbow - _truth(s, 'elbow')), 0.002)
    assert rms(np.rad2deg(result.elbow_flexion) - s.truth.elbow_flexion) < 0.3
    assert rms(np.rad2deg(result.forearm_rotation) - s.truth.forearm_rotation) < 0.5


def test_rolls_recovered(sessions):
    result = _quiet_track(sessions("reaching"))
    assert result.info.roll_source == "flexion"
    for name, mount in (("upper_arm", GEOMETRY.upper_arm_sensor),
                        ("forearm", GEOMETRY.forearm_sensor)):
        err = (np.rad2deg(getattr(result.info, f"{name}_roll") - mount.roll) + 180) % 360 - 180
        assert abs(err) < 2.0, name


def test_isb_angles_match_closed_form(sessions):
    s = sessions("reaching", noise=0.0)
    result = _quiet_track(s)
    raised = s.truth.shoulder_elevation.to_numpy() > 20
    est = np.rad2deg(result.shoulder_angles[raised])
    ref = s.truth[["shoulder_plane_of_elevation", "shoulder_elevation",
                   "shoulder_axial_rotation"]].to_numpy()[raised]
    diff = (est - ref + 180) % 360 - 180
    npt.assert_array_less(np.abs(diff), 1.0)


def test_noisy_reaching_beats_plain_vqf_and_paper(sessions):
    s = sessions("reaching")
    errors = {}
    for method in ("armtrack", "vqf", "zhou2008"):
        result = _quiet_track(s, method)
        errors[method] = (aligned_position_errors(result.wrist, _truth(s, "wrist"))["rms"],
                          rms(np.rad2deg(result.elbow_flexion) - s.truth.elbow_flexion))
    assert errors["armtrack"][0] < 0.01 and errors["armtrack"][1] < 2.0
    assert errors["armtrack"][0] <= errors["vqf"][0]
    assert errors["armtrack"][0] < errors["zhou2008"][0]


def test_hinge_correction_removes_injected_heading_drift(sessions):
    s = sessions("reaching", noise=0.0)
    t = s.truth.time.to_numpy()
    q_ua = s.truth[[f"upper_arm_q{c}" for c in "wxyz"]].to_numpy()
    q_fa = s.truth[[f"forearm_q{c}" for c in "wxyz"]].to_numpy()
    upper = kinematics.segment_orientation(q_ua, GEOMETRY.upper_arm_sensor.roll)
    fore = kinematics.segment_orientation(q_fa, GEOMETRY.forearm_sensor.roll)
    drift = np.deg2rad(8.0) * t / t[-1]
    drifted = quat_multiply(quat_from_rotvec(drift[:, None] * [0, 0, 1.0]), fore)
    corrected, heading = calibration.hinge_heading_correction(upper, drifted, 25.0)
    moving = (t > 5) & (t < t[-1] - 5)
    before = np.rad2deg((to_rotation(drifted).inv() * to_rotation(fore)).magnitude())[moving]
    after = np.rad2deg((to_rotation(corrected).inv() * to_rotation(fore)).magnitude())[moving]
    assert rms(after) < 0.3 * rms(before)
    assert np.abs(np.rad2deg(heading[moving]) + np.rad2deg(drift[moving])).mean() < 1.5


def test_strapdown_paper_rule_against_a_loop():
    """Reference implementation of eq. (2): R[k+1] = R[k](I + S dt), re-orthonormalised."""
    rng = np.random.default_rng(3)
    gyr = rng.normal(scale=2.0, size=(60, 3))
    fs = 25.0
    q0 = from_rotation(to_rotation(np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm(
        [0.9, 0.1, -0.3, 0.2])))
    R = to_rotation(q0).as_matrix()
    expected = [R]
    for w in gyr[:-1]:
        S = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        M = R @ (np.eye(3) + S / fs)
        u, _, vt = np.linalg.svd(M)
        R = u @ vt
        expected.append(R)
    fast = to_rotation(orientation.strapdown(gyr, fs, q0, rule="paper")).as_matrix()
    npt.assert_allclose(fast, np.array(expected), rtol=1e-05, atol=1e-09)


def test_streaming_matches_causal_batch(sessions):
    s = sessions("reaching", noise=1.0)
    p = s.imu.points["forearm"]
    batch = orientation.vqf_orientation(p.gyr, p.acc, p.mag, 25.0, offline=False)["quat"]
    stream = orientation.StreamingOrientation(25.0, "vqf")
    chunks = [stream.update(p.gyr[i:i + 37], p.acc[i:i + 37], p.mag[i:i + 37])
              for i in range(0, len(p.gyr), 37)]
    npt.assert_allclose(np.vstack(chunks), batch, rtol=1e-05, atol=1e-10)
    strap = orientation.StreamingOrientation(25.0, "strapdown")
    parts = [strap.update(p.gyr[i:i + 50], p.acc[i:i + 50], p.mag[i:i + 50])
             for i in range(0, len(p.gyr), 50)]
    whole = orientation.strapdown(p.gyr, 25.0, orientation.initial_orientation(
        p.acc[:50], p.mag[:50]))
    npt.assert_allclose(np.vstack(parts), whole, rtol=1e-05, atol=1e-09)


def test_initial_orientation_is_enu():
    inc = np.deg2rad(64)
    field = 50 * np.array([0, np.cos(inc), -np.sin(inc)])
    true = to_rotation(quat_from_rotvec(np.array([0.3, -1.2, 2.0])))
    acc = true.inv().apply([0, 0, 9.81])
    mag = true.inv().apply(field)
    q = orientation.initial_orientation(acc, mag)
    assert (to_rotation(q).inv() * true).magnitude() < 1e-9






def test_short_and_long_gaps_in_tracking(sessions):
    s = sessions("reaching")
    import copy

    rec = copy.deepcopy(s.imu)
    rec.points["forearm"].gyr[200:203] = np.nan
    with pytest.warns(ArmtrackWarning, match="interpolated"):
        result = track(rec, L_UA, L_FA)
    assert result.interpolated[200:203].all() and np.isfinite(result.wrist).all()
    rec.points["upper_arm"].acc[300:340] = np.nan
    with pytest.warns(ArmtrackWarning, match="split the recording"):
        result = track(rec, L_UA, L_FA)
    assert np.isnan(result.wrist[300:340]).all() and np.isfinite(result.wrist[345:]).all()


def test_angles_of_stretches_equal_the_whole_arrays(sessions):
    """The joint angles, computed stretch by stretch beside the shoulder smoother, are the
    kinematics of the whole segment arrays (NaN across the long gap)."""
    import copy

    rec = copy.deepcopy(sessions("reaching").imu)
    rec.points["upper_arm"].acc[300:340] = np.nan
    with pytest.warns(ArmtrackWarning, match="split the recording"):
        result = track(rec, L_UA, L_FA)
    upper, fore = result.upper_arm, result.forearm
    thorax = kinematics.thorax_frame(upper[:result.info.start_samples])
    npt.assert_array_equal(result.elbow_flexion, kinematics.elbow_flexion(upper, fore))
    npt.assert_array_equal(result.forearm_rotation, kinematics.forearm_rotation(upper, fore))
    npt.assert_allclose(result.shoulder_angles, kinematics.isb_shoulder_angles(upper, thorax),
                        rtol=0, atol=1e-12)
    assert np.isnan(result.elbow_flexion[300:340]).all()
    assert np.isfinite(result.shoulder_angles[345:]).all()


def test_joint_angles_put_by_rows(sessions):
    result = track(sessions("reaching").imu, L_UA, L_FA)
    thorax = kinematics.thorax_frame(result.upper_arm[:result.info.start_samples])
    whole = kinematics.JointAngles.of(result.upper_arm, result.forearm, thorax)
    n = len(result.time)
    pieced = kinematics.JointAngles.missing(n)
    for rows in (slice(0, n // 3), slice(n // 2, n)):
        pieced.put(rows, kinematics.JointAngles.of(result.upper_arm[rows],
                                                   result.forearm[rows], thorax))
    npt.assert_array_equal(pieced.elbow_flexion[:n // 3], whole.elbow_flexion[:n // 3])
    npt.assert_allclose(pieced.shoulder[n // 2:], whole.shoulder[n // 2:], rtol=0, atol=1e-12)
    assert np.isnan(pieced.forearm_rotation[n // 3:n // 2]).all()
    assert np.isnan(pieced.shoulder[n // 3:n // 2]).all()


def _drop_forearm(imu):
    del imu.points["forearm"]


def _drop_forearm_gyro(imu):
    imu.points["forearm"].gyr = None


def _stick_upper_arm_gyro(imu):
    imu.points["upper_arm"].gyr[:] = 0.01


def _shorten(imu):
    for p in imu.points.values():
        p.acc, p.gyr, p.mag = p.acc[:40], p.gyr[:40], p.mag[:40]


def _contradict_rate(imu):
    imu.timestamps = np.arange(imu.n_samples) / 100.0


def _drop_forearm_magnetometer(imu):
    imu.points["forearm"].mag = None


def _saturate_forearm_gyro(imu):
    np.clip(imu.points["forearm"].gyr, -1.0, 1.0, out=imu.points["forearm"].gyr)


@pytest.mark.parametrize("spoil, lengths, message", [
    (_drop_forearm, (L_UA, L_FA), "missing forearm"),
    (_drop_forearm_gyro, (L_UA, L_FA), "no GYRO"),
    (_stick_upper_arm_gyro, (L_UA, L_FA), "constant"),
    (_shorten, (L_UA, L_FA), "at least 2 s"),
    (_contradict_rate, (L_UA, L_FA), "disagrees with the time column"),
    (None, (300.0, 260.0), "implausible"),  # millimetres
])
def test_bad_inputs_are_refused(sessions, spoil, lengths, message):
    import copy

    imu = copy.deepcopy(sessions("reaching").imu)
    if spoil is not None:
        spoil(imu)
    with pytest.raises(ArmtrackError, match=message):
        track(imu, *lengths)


@pytest.mark.parametrize("spoil, message", [
    (_drop_forearm_magnetometer, "no magnetometer"),
    (_saturate_forearm_gyro, "saturated"),
])
def test_questionable_inputs_warn(sessions, spoil, message):
    import copy

    imu = copy.deepcopy(sessions("reaching").imu)
    spoil(imu)
    with pytest.warns(ArmtrackWarning, match=message):
        track(imu, L_UA, L_FA)


def test_non_static_start_warns():
    from armtrack.simulate import simulate_task

    s = simulate_task("reaching", GEOMETRY, seed=2, optical=False)
    moving = s.imu
    for p in moving.points.values():  # drop the still window
        p.acc, p.gyr, p.mag = p.acc[60:], p.gyr[60:], p.mag[60:]
    with pytest.warns(ArmtrackWarning, match="not static"):
        track(moving, L_UA, L_FA)


def test_smooth_slowly_matches_direct_gaussian():
    from scipy.ndimage import gaussian_filter1d

    rng = np.random.default_rng(0)
    x = np.cumsum(rng.normal(size=20000)) + 5 * np.sin(np.arange(20000) / 900)
    fast = calibration.smooth_slowly(x, 400.0)
    direct = gaussian_filter1d(x, 400.0, mode="nearest")
    npt.assert_array_less(np.abs(fast - direct)[2000:-2000], 0.01 * np.ptp(direct))


def test_euler_yxy_matches_scipy():
    from scipy.spatial.transform import Rotation

    rots = Rotation.random(200, random_state=4)
    ours = kinematics.euler_yxy(rots.as_matrix())
    npt.assert_allclose(Rotation.from_euler('YXY', ours).as_matrix(), rots.as_matrix(), rtol=1e-05, atol=1e-09)
    npt.assert_allclose(ours, rots.as_euler('YXY'), rtol=1e-05, atol=1e-07)
    locked = np.concatenate([Rotation.from_euler("Y", [[0.3], [-1.0]]).as_matrix(),
                             Rotation.from_euler("YXY", [[0.4, np.pi, 0.0]]).as_matrix()])
    back = Rotation.from_euler("YXY", kinematics.euler_yxy(locked)).as_matrix()
    npt.assert_allclose(back, locked, rtol=1e-05, atol=1e-09)


def test_isb_shoulder_angles_match_scipy():
    from scipy.spatial.transform import Rotation

    upper = from_rotation(Rotation.random(300, random_state=6))
    upper[7] = np.nan
    thorax = kinematics.thorax_frame(upper[:5])
    ours = kinematics.isb_shoulder_angles(upper, thorax)
    relative = thorax.T @ to_rotation(upper[np.arange(300) != 7]).as_matrix() \
        @ kinematics.SEGMENT_FROM_ISB_HUMERUS
    a, b, c = Rotation.from_matrix(relative).as_euler("YXY").T
    expected = np.column_stack([a - np.pi, b, c - np.pi])
    difference = np.angle(np.exp(1j * (ours[np.arange(300) != 7] - expected)))
    npt.assert_array_less(np.abs(difference), 1e-06)
    assert np.all(np.isnan(ours[7]))


@pytest.mark.parametrize("sidecar, given, expected", [
    (None, None, "interval"),          # real sensors: the mean over the period
    ("instant", None, "instant"),      # the simulator says its rows are instants
    ("instant", "interval", "interval"),
])
def test_rate_timing_comes_from_the_sidecar_unless_given(sessions, sidecar, given, expected):
    import copy

    imu = copy.deepcopy(sessions("reaching").imu)
    imu.metadata.pop("SampleTiming", None)
    if sidecar:
        imu.metadata["SampleTiming"] = sidecar
    assert track(imu, L_UA, L_FA, rate_timing=given).info.rate_timing == expected


@pytest.mark.parametrize("task", ["reaching", "rotation"])
def test_period_mean_samples_are_read_best_as_intervals(task):
    from armtrack.simulate import simulate_task

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task(task, GEOMETRY, fs=25.0, seed=1, optical=False,
                                sample_timing="interval")
        errors = {timing: np.rad2deg(np.sqrt(np.mean(
            (track(session.imu, L_UA, L_FA, rate_timing=timing).elbow_flexion
             - np.deg2rad(session.truth.elbow_flexion.to_numpy())) ** 2)))
            for timing in ("interval", "instant")}
    assert session.imu.metadata["SampleTiming"] == "interval"
    # a half-sample lag of the rates at 25 Hz costs degrees of flexion
    assert errors["interval"] < 0.6 * errors["instant"], errors


@pytest.mark.parametrize("gap", [False, True])
def test_tracking_uses_the_recordings_arrays_and_leaves_them_as_they_were(sessions, gap):
    # sensor_arrays hands the recording's own C-ordered triads on (read-only) where it has
    # nothing to fill; the tracker must never write into them
    import copy

    from armtrack.tracking.pipeline import sensor_arrays

    rec = copy.deepcopy(sessions("reaching", seed=3).imu)  # the fixture's session is shared
    for point in rec.points.values():
        for kind in ("acc", "gyr", "mag"):
            setattr(point, kind, np.ascontiguousarray(getattr(point, kind)))
    if gap:
        rec.points["forearm"].gyr[400:403] = np.nan
    before = {(name, kind): getattr(point, kind).copy()
              for name, point in rec.points.items() for kind in ("acc", "gyr", "mag")}
    acc, gyr, mag, _ = sensor_arrays(rec.points["upper_arm"], rec.sampling_frequency, "sim")
    assert np.shares_memory(gyr, rec.points["upper_arm"].gyr)
    assert not (acc.flags.writeable or gyr.flags.writeable or mag.flags.writeable)
    with pytest.raises(ValueError, match="read-only"):
        gyr[0, 0] = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmtrackWarning)
        _, gyr, _, _ = sensor_arrays(rec.points["forearm"], rec.sampling_frequency, "sim")
        assert np.shares_memory(gyr, rec.points["forearm"].gyr) == (not gap)
        track(rec, L_UA, L_FA)
    for (name, kind), values in before.items():
        npt.assert_array_equal(getattr(rec.points[name], kind), values,
                               err_msg=f"{name} {kind}")


def _turned_about_z(point, degrees: float) -> None:
    """The sensor as if strapped turned by ``degrees`` about its own z axis: its x axis no
    longer along the bone (at 90 deg the device's y is along it, at 180 its x is reversed)."""
    c, s = np.cos(np.deg2rad(degrees)), np.sin(np.deg2rad(degrees))
    sensor_from_strapped = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    point.acc, point.gyr, point.mag = (v @ sensor_from_strapped.T
                                       for v in (point.acc, point.gyr, point.mag))


def _swapped(imu):
    """The recording with its two sensors' signals swapped (the ports' order mixed up)."""
    import copy

    imu = copy.deepcopy(imu)
    upper, fore = imu.points["upper_arm"], imu.points["forearm"]
    for kind in ("acc", "gyr", "mag"):
        first, second = getattr(upper, kind), getattr(fore, kind)
        setattr(upper, kind, second)
        setattr(fore, kind, first)
    return imu


def _swap_warnings(imu) -> list[str]:
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        track(imu, L_UA, L_FA)
    return [str(w.message) for w in caught if "may be swapped" in str(w.message)]


@pytest.mark.parametrize("task", ["reaching", "rotation", "lambdacal"])
def test_swapped_sensors_warn(sessions, task):
    """The upper-arm sensor turning much faster than the forearm's (reaching: 2.1 times
    here) says the two were swapped; the other tasks' own sensors never do."""
    said = _swap_warnings(_swapped(sessions(task).imu))
    assert len(said) == 1 and "upper_arm sensor turned" in said[0]
    assert _swap_warnings(sessions(task).imu) == []


@pytest.mark.parametrize("task", ["shrugging", "circle", "rectangle"])
@pytest.mark.parametrize("profile", ["ideal", "realistic"])
def test_sensors_in_their_places_never_warn_of_a_swap(task, profile):
    """Shrugs, circles and rectangles, where the upper arm turns about as fast as the
    forearm (circles: up to 1.24 times), of a left arm on the realistic profile: no
    warning."""
    from armtrack.simulate import Realism, random_geometry, simulate_task

    session = simulate_task(task, random_geometry(np.random.default_rng(1003)), fs=25.0,
                            seed=3, optical=False, duration=20.0,
                            realism=Realism.profile(profile), side="left")
    assert _swap_warnings(session.imu) == []


@pytest.mark.parametrize("point, degrees, warned", [
    ("forearm", 90.0, "forearm sensor's x axis lies 90 deg"),
    ("upper_arm", 180.0, "upper_arm sensor's x axis lies 180 deg"),
    ("forearm", 10.0, None),  # a strap a little off its bone: within the relaxed start's
])
def test_a_sensor_whose_x_axis_is_not_along_the_hanging_bone_warns(sessions, point, degrees,
                                                                   warned):
    import copy
    import warnings

    imu = copy.deepcopy(sessions("reaching").imu)
    _turned_about_z(imu.points[point], degrees)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        track(imu, L_UA, L_FA)
    said = [str(w.message) for w in caught if "from the downward vertical" in str(w.message)]
    if warned is None:
        assert said == []
    else:
        assert len(said) == 1 and warned in said[0]
