"""The simulator checked against physics, not against itself."""

import numpy as np
import numpy.testing as npt
import pytest
from scipy.spatial.transform import Rotation

from armtrack.core.rotations import quat_cumulative_product, quat_from_rotvec, to_rotation
from armtrack.simulate import ArmGeometry, SensorMount, arm_state, simulate_task, task_trajectory
from armtrack.simulate.sensors import earth_field, ideal_imu

GEOMETRY = ArmGeometry(
    upper_arm_length=0.31, forearm_length=0.27,
    upper_arm_sensor=SensorMount(0.025, 0.045, roll=0.7),
    forearm_sensor=SensorMount(0.02, 0.03, roll=-2.1), facing=0.4)
TASKS = ["reaching", "shrugging", "rotation", "circle", "rectangle", "lambdacal",
         "humeralrotation"]


@pytest.fixture(scope="module", params=TASKS)
def fine(request):
    """Exact kinematics on a 1 kHz grid."""
    duration = 30.0 if request.param in ("circle", "rectangle") else None
    trajectory = task_trajectory(request.param, GEOMETRY, np.random.default_rng(3), duration)
    t = np.arange(0, trajectory.t1, 1e-3)
    return request.param, t, arm_state(GEOMETRY, trajectory, t)


def test_rest_reads_gravity_and_earth_field():
    session = simulate_task("reaching", GEOMETRY, noise=0.0, seed=5)
    still = session.imu.time < 1.9
    field = earth_field(50.0, 64.0)
    for point in session.imu.points.values():
        npt.assert_allclose(np.linalg.norm(point.acc[still], axis=1), 9.81, rtol=1e-05, atol=0.002)
        npt.assert_allclose(np.linalg.norm(point.gyr[still], axis=1), 0.0, rtol=1e-05, atol=0.001)
        npt.assert_allclose(np.linalg.norm(point.mag[still], axis=1), 50.0, rtol=1e-05, atol=0.01)
        # inclination: angle between gravity (up) and the field
        cos = np.sum(point.acc[still] * point.mag[still], axis=1) / (
            np.linalg.norm(point.acc[still], axis=1) * np.linalg.norm(point.mag[still], axis=1))
        npt.assert_allclose(np.rad2deg(np.arccos(cos)), 90 + 64, rtol=1e-05, atol=0.05)
    npt.assert_allclose(field, [0, 50 * np.cos(np.deg2rad(64)), -50 * np.sin(np.deg2rad(64))], rtol=1e-05, atol=1e-08)


def test_start_pose_is_arm_hanging_straight(fine):
    _, t, state = fine
    start = t < 1.9
    down = np.array([0.0, 0.0, -1.0])
    axes = state.upper_arm.rotation[start][:, :, 0]
    npt.assert_allclose(axes, np.broadcast_to(down, axes.shape), rtol=1e-05, atol=1e-09)
    axes = state.forearm.rotation[start][:, :, 0]
    npt.assert_allclose(axes, np.broadcast_to(down, axes.shape), rtol=1e-05, atol=1e-09)
    wrist = state.wrist[start]
    npt.assert_allclose(wrist, np.broadcast_to([0, 0, -0.58], wrist.shape), rtol=1e-05, atol=1e-09)


def test_integrated_gyro_reproduces_orientation(fine):
    task, t, state = fine
    dt = t[1] - t[0]
    for segment in (state.upper_arm, state.forearm):
        rot = segment.rotation
        body_rate = np.einsum("nji,nj->ni", rot, segment.angular_velocity)
        mid = 0.5 * (body_rate[1:] + body_rate[:-1])
        increments = quat_from_rotvec(mid * dt)
        q0 = Rotation.from_matrix(rot[0]).as_quat()[[3, 0, 1, 2]]
        q = quat_cumulative_product(np.vstack([q0, increments]))
        error = (to_rotation(q).inv() * Rotation.from_matrix(rot)).magnitude()
        assert np.rad2deg(error.max()) < 0.05, task


def test_acceleration_is_second_derivative_of_position(fine):
    task, t, state = fine
    trajectory = task_trajectory(task, GEOMETRY, np.random.default_rng(3),
                                 30.0 if task in ("circle", "rectangle") else None)
    h = 1e-4
    t = t[::7][1:-1]
    before, now, after = (arm_state(GEOMETRY, trajectory, t + d) for d in (-h, 0.0, h))
    for name in ("upper_arm", "forearm"):
        pos = [getattr(s, f"{name}_sensor_position") for s in (before, now, after)]
        numeric = (pos[2] - 2 * pos[1] + pos[0]) / h**2
        acc = getattr(now, f"{name}_sensor_acceleration")
        scale = max(1.0, np.abs(acc).max())
        npt.assert_array_less(np.abs(numeric - acc), 0.0001 * scale, err_msg=(task, name))
        # and the accelerometer model: R f - g equals that acceleration
        seg = getattr(now, name)
        mount = getattr(GEOMETRY, f"{name}_sensor")
        rot = seg.rotation @ mount.segment_from_sensor()
        f, _, _ = ideal_imu(rot, seg.angular_velocity, acc, np.zeros(3))
        free = np.einsum("nij,nj->ni", rot, f) - [0, 0, 9.81]
        npt.assert_array_less(np.abs(free - numeric), 0.0001 * scale)


def test_segment_lengths_and_elbow_constraint(fine):
    _, _, state = fine
    npt.assert_allclose(np.linalg.norm(state.elbow - state.shoulder, axis=1), 0.31, rtol=1e-05, atol=1e-08)
    npt.assert_allclose(np.linalg.norm(state.wrist - state.elbow, axis=1), 0.27, rtol=1e-05, atol=1e-08)
    # hinge: the forearm axis stays perpendicular to the upper arm's flexion (z) axis
    dot = np.sum(state.forearm.rotation[:, :, 0] * state.upper_arm.rotation[:, :, 2], axis=1)
    npt.assert_array_less(np.abs(dot), 1e-09)


def test_task_ranges():
    reaching = simulate_task("reaching", GEOMETRY, noise=0, seed=1, optical=False).truth
    assert 95 <= reaching.elbow_flexion.max() <= 101 and reaching.elbow_flexion.iloc[-1] < 1
    assert reaching[["shoulder_x", "shoulder_y", "shoulder_z"]].abs().to_numpy().max() == 0
    shrug = simulate_task("shrugging", GEOMETRY, noise=0, seed=1, optical=False).truth
    assert 0.07 <= shrug.shoulder_z.max() <= 0.09
    rotation = simulate_task("rotation", GEOMETRY, noise=0, seed=1, optical=False).truth
    assert 60 <= rotation.forearm_rotation.max() <= 76
    assert 60 <= -rotation.forearm_rotation.min() <= 76
    # the shoulder's internal/external rotation test: the humerus turns +-30-40 deg about
    # its own axis, the elbow at 90 deg, the shoulder still
    humeral = simulate_task("humeralrotation", GEOMETRY, noise=0, seed=1, optical=False).truth
    axial = humeral.shoulder_axial_rotation
    assert 60 <= axial.max() - axial.min() <= 80
    assert 89 <= humeral.elbow_flexion.max() <= 91
    assert humeral[["shoulder_x", "shoulder_y", "shoulder_z"]].abs().to_numpy().max() == 0


@pytest.mark.parametrize("task,size", [("circle", 0.10), ("rectangle", None)])
def test_designed_paths_lie_on_the_desk(task, size):
    truth = simulate_task(task, GEOMETRY, noise=0, seed=1, optical=False, duration=40,
                          tracing=None).truth
    drawing = truth[(truth.time > 6) & (truth.time < 30)]
    wrist = drawing[["wrist_x", "wrist_y", "wrist_z"]].to_numpy()
    assert np.ptp(wrist[:, 2]) < 1e-6  # on a horizontal plane
    npt.assert_allclose(wrist[:, 2], 0.75 - GEOMETRY.shoulder_height + 0.03, rtol=1e-05, atol=1e-06)
    centred = wrist[:, :2] - 0.5 * (wrist[:, :2].max(axis=0) + wrist[:, :2].min(axis=0))
    radius = np.linalg.norm(centred, axis=1)
    if size:
        npt.assert_allclose(radius, size, rtol=1e-05, atol=0.002)
    else:
        # the rectangle's sides, in the subject frame
        c, s = np.cos(GEOMETRY.facing), np.sin(GEOMETRY.facing)
        local = centred @ np.array([[c, -s], [s, c]])
        npt.assert_allclose(np.ptp(local, axis=0), [0.2, 0.14], rtol=1e-05, atol=0.001)


def test_subjects_trace_the_printed_circle_imperfectly():
    spreads, radii = [], []
    for seed in range(4):
        truth = simulate_task("circle", GEOMETRY, noise=0, seed=seed, optical=False,
                              duration=40).truth
        drawing = truth[(truth.time > 6) & (truth.time < 30)]
        wrist = drawing[["wrist_x", "wrist_y", "wrist_z"]].to_numpy()
        centred = wrist[:, :2] - wrist[:, :2].mean(axis=0)
        radius = np.linalg.norm(centred, axis=1)
        radii.append(radius.mean())
        spreads.append(radius.std())
        assert np.std(wrist[:, 2]) < 3e-3  # still on the desk, within millimetres
        end = truth[truth.time > truth.time.max() - 1.0]
        npt.assert_array_less(np.ptp(end[['wrist_x', 'wrist_y', 'wrist_z']].to_numpy(), axis=0), 0.0001)
    # sizes a few percent off the printed 0.10 m, and wander of millimetres, differing by seed
    assert all(abs(r - 0.10) < 0.01 for r in radii) and np.ptp(radii) > 5e-4
    assert all(1e-3 < s < 8e-3 for s in spreads)


def test_deterministic():
    a = simulate_task("shrugging", GEOMETRY, seed=11)
    b = simulate_task("shrugging", GEOMETRY, seed=11)
    c = simulate_task("shrugging", GEOMETRY, seed=12)
    npt.assert_array_equal(a.imu.points['forearm'].gyr, b.imu.points['forearm'].gyr)
    npt.assert_array_equal(a.optical.points['acromion'].pos, b.optical.points['acromion'].pos)
    assert not np.array_equal(a.imu.points["forearm"].gyr, c.imu.points["forearm"].gyr)


def test_optical_is_lab_frame_with_clock_offset():
    session = simulate_task("reaching", GEOMETRY, noise=0, seed=2)
    info = session.info["optical"]
    rot = np.array(info["lab_from_world_rotation"])
    trans = np.array(info["lab_from_world_translation_m"])
    wrist_lab = session.optical.points["wrist_centre"].pos
    t_opt = session.optical.time
    # optical sample at t_opt is IMU time t_opt - offset; compare with the truth there
    truth = session.truth
    k = np.searchsorted(t_opt, truth.time + info["clock_offset_s"])
    ok = (k < len(t_opt)) & np.isclose(t_opt[np.minimum(k, len(t_opt) - 1)],
                                       truth.time + info["clock_offset_s"])
    world = (wrist_lab[k[ok]] - trans) @ rot
    expected = truth[["wrist_x", "wrist_y", "wrist_z"]].to_numpy()[ok]
    good = np.all(np.isfinite(world), axis=1)
    assert good.mean() > 0.9
    err = np.linalg.norm(world[good] - expected[good], axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.005  # marker noise + soft tissue
