"""The realistic profile's effects, each alone: it changes what it should, and the idealised
profile stays exactly as it was."""

import warnings

import numpy as np
import numpy.testing as npt
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from armtrack.simulate import EFFECTS, ArmGeometry, Realism, simulate_task
from tests.conftest import GEOMETRY

TASK_OF = {"continuous_shrugs": "shrugging"}


def _session(task, realism, seed=5, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate_task(task, GEOMETRY, fs=25.0, seed=seed, optical=False,
                             realism=realism, **options)


def test_the_ideal_profile_is_the_simulator_as_it_was():
    plain = _session("reaching", None)
    ideal = _session("reaching", Realism.ideal())
    npt.assert_array_equal(plain.imu.points["forearm"].gyr, ideal.imu.points["forearm"].gyr)
    pd.testing.assert_frame_equal(plain.truth, ideal.truth)


@pytest.mark.parametrize("effect", EFFECTS)
def test_each_effect_alone_changes_the_session(effect):
    task = TASK_OF.get(effect, "reaching")
    ideal, real = _session(task, Realism.ideal()), _session(task, Realism.only(effect))
    assert real.info["realism"] == effect
    if effect == "length_error":  # only what the tape measure says differs
        lengths = real.info["measured_lengths_m"]
        assert 0 < abs(lengths["upper_arm_length"] - GEOMETRY.upper_arm_length) < 0.04
        return
    point = "forearm" if effect == "carrying_angle" else "upper_arm"  # the elbow's own
    a, b = ideal.imu.points[point], real.imu.points[point]
    n = min(len(a.acc), len(b.acc))
    assert not np.allclose(np.hstack([a.acc[:n], a.gyr[:n], a.mag[:n]]),
                           np.hstack([b.acc[:n], b.gyr[:n], b.mag[:n]]), atol=1e-6)


def test_strap_tilt_leaves_the_sensor_axis_within_five_degrees_of_the_bone():
    for seed in range(5):
        info = _session("reaching", Realism.only("strap_tilt"), seed=seed).info["geometry"]
        for name in ("upper_arm_sensor", "forearm_sensor"):
            tilt = np.hypot(*info[name]["tilt"])
            assert 0 < tilt <= np.deg2rad(5.0) + 1e-12


def test_the_relaxed_start_is_flexed_and_abducted():
    truth = _session("reaching", Realism.only("relaxed_start")).truth
    assert 4.0 <= truth.elbow_flexion.iloc[0] <= 12.0
    assert truth.forearm_rotation.iloc[0] == 0.0  # relative to the start pose
    wrist = truth[["wrist_x", "wrist_y", "wrist_z"]].to_numpy()
    arm = np.linalg.norm(wrist[0])
    assert arm < GEOMETRY.upper_arm_length + GEOMETRY.forearm_length  # no longer straight


def test_continuous_shrugs_never_pause():
    truth = _session("shrugging", Realism.only("continuous_shrugs"), duration=20.0).truth
    height = truth.shoulder_z.to_numpy()
    moving = slice(int(4 * 25), int(16 * 25))
    speed = np.abs(np.gradient(height, 1 / 25))[moving]
    # the pausing shrug holds still at top and bottom for a third of each cycle
    assert np.mean(speed < 0.01) < 0.12


def test_a_session_can_end_mid_movement():
    truth = _session("reaching", Realism.only("end_mid_movement")).truth
    wrist = truth[["wrist_x", "wrist_y", "wrist_z"]].to_numpy()
    assert np.linalg.norm(wrist[-1] - wrist[-2]) * 25 > 0.01  # still moving at the end


def test_the_skin_lags_the_humeral_axial_rotation():
    ideal = _session("reaching", Realism.ideal())
    soft = _session("reaching", Realism.only("soft_tissue"))

    def sensor(session):
        q = session.truth[[f"upper_arm_q{c}" for c in "wxyz"]].to_numpy()
        return Rotation.from_quat(q[:, [1, 2, 3, 0]])

    twist = (sensor(ideal).inv() * sensor(soft)).magnitude()
    assert 0.0 < twist.max() < np.deg2rad(40)  # 30 % of the humeral axial rotation


def test_period_means_equal_instants_at_rest():
    instants = _session("reaching", Realism.ideal(), noise=0.0)
    means = _session("reaching", Realism.only("period_means"), noise=0.0)
    assert means.imu.metadata["SampleTiming"] == "interval"
    still = slice(5, 40)  # the static start
    npt.assert_allclose(means.imu.points["forearm"].acc[still],
                        instants.imu.points["forearm"].acc[still], atol=1e-3)


def test_the_field_varies_over_the_arm_with_a_gradient():
    session = _session("reaching", Realism.only("field_gradient"), noise=0.0)
    strength = np.linalg.norm(session.imu.points["forearm"].mag, axis=1)
    assert 0.2 < np.ptp(strength) < 20.0  # uT over tens of centimetres of reach


def test_both_sensors_are_in_one_field(monkeypatch):
    # a room has one field: the gradient is the room's, not each sensor's own
    from armtrack.simulate import skin

    seen = []
    original = skin.SkinSensor.__init__

    def recording(self, *args, **kwargs):
        original(self, *args, **kwargs)
        seen.append(np.asarray(args[-1] if len(args) > 6 else kwargs["gradient"]))

    monkeypatch.setattr(skin.SkinSensor, "__init__", recording)
    _session("reaching", Realism.only("field_gradient"), noise=0.0)
    assert len(seen) == 2
    npt.assert_array_equal(seen[0], seen[1])
    npt.assert_allclose(np.linalg.norm(seen[0]), 15.0)  # uT/m, Frobenius
    npt.assert_allclose(seen[0], seen[0].T)
    npt.assert_allclose(np.trace(seen[0]), 0.0, atol=1e-12)


def test_geometry_is_left_untouched():
    before = ArmGeometry()
    _session("reaching", Realism.realistic())
    assert before == ArmGeometry()


def test_a_carrying_angle_leans_the_straight_forearm_and_fades_with_flexion():
    """The oblique hinge (Van Roy et al. 2005): the straight arm's forearm leans laterally by
    the carrying angle, which the truth's flexion (the angle between the long axes, SPEC)
    reads; the lean fades as the elbow flexes, to a slight varus at full flexion."""
    from dataclasses import replace

    from armtrack.simulate.arm import arm_state
    from armtrack.simulate.profiles import Trajectory
    from armtrack.simulate.realism import CARRYING_ANGLE_RANGE

    session = _session("reaching", Realism.only("carrying_angle"))
    carrying = session.info["geometry"]["carrying_angle"]
    assert CARRYING_ANGLE_RANGE[0] <= carrying <= CARRYING_ANGLE_RANGE[1]
    npt.assert_allclose(session.truth.elbow_flexion.iloc[0], np.rad2deg(carrying), atol=1e-9)
    # the forearm's lean across the flexion plane (off the upper arm's z), by flexion
    grid = np.linspace(0.0, 1.0, 1001)  # flexion from 0 to 180 deg in 1 s
    pose = np.zeros((len(grid), 8))
    pose[:, 3] = np.pi * grid
    state = arm_state(replace(GEOMETRY, carrying_angle=carrying), Trajectory(grid, pose),
                      np.array([0.0, 0.5, 1.0]))
    lean = np.arcsin(np.sum(state.upper_arm.rotation[:, :, 2]
                            * state.forearm.rotation[:, :, 0], axis=1))
    npt.assert_allclose(lean[0], carrying, atol=1e-12)
    assert 0.0 < lean[1] < carrying and -np.deg2rad(3.0) < lean[2] < 0.0


def test_a_carrying_angle_leaves_the_designed_paths_on_their_path():
    """The inverse kinematics of an oblique hinge: a circle traced with a carrying angle
    puts the wrist where the idealised arm puts it (the person traces the same path); the
    hanging start differs (the straight forearm leans by the carrying angle)."""
    ideal = _session("circle", Realism.ideal())
    carried = _session("circle", Realism.only("carrying_angle"))
    wrist = ["wrist_x", "wrist_y", "wrist_z"]
    drawing = (ideal.truth.time >= 5.0).to_numpy()  # after the start and the move to the desk
    npt.assert_allclose(carried.truth[wrist].to_numpy()[drawing],
                        ideal.truth[wrist].to_numpy()[drawing], rtol=0, atol=1e-9)
    assert not np.allclose(carried.truth.elbow_flexion, ideal.truth.elbow_flexion, atol=0.5)

