"""The upper arm's long axis from the sensors' accelerations (armtrack.tracking.lever_arms):
the levers against a rigid arm whose sensor signals are differentiated from its positions
here (not the simulator's chain), the in-plane turn's checks, and what a strap tilted in the
flexion plane leaves of elbow flexion in tracking."""

import warnings
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from armtrack.core.rotations import from_rotation
from armtrack.reports.summary import recording_errors
from armtrack.simulate import Realism, random_geometry, simulate_task
from armtrack.tracking import lever_arms
from armtrack.tracking.pipeline import track

GRAVITY = np.array([0.0, 0.0, 9.81])
#: a right arm hanging: segment x down, y forward, z lateral (the package's start pose)
HANGING = Rotation.from_matrix([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


def _rates(rotations: Rotation, fs: float) -> np.ndarray:
    """Body-frame angular velocity (N, 3), rad/s, by central differences of the rotations."""
    step = (rotations[:-2].inv() * rotations[2:]).as_rotvec() * (fs / 2.0)
    return np.vstack([step[:1], step, step[-1:]])


def _rigid_arm(fs=1000.0, keep=10, duration=20.0, still=2.0):
    """A rigid arm about a still shoulder, swung forward and out while the elbow flexes;
    both sensors tilted off their bones and off the skin by known amounts.  Specific forces
    are the sensors' positions differentiated twice here, the rates the orientations'
    differences; rows every ``keep``-th of ``fs``."""
    t = np.arange(0.0, still + duration, 1.0 / fs)
    moving = np.clip(t - still, 0.0, None)
    tau = np.clip(moving / 1.5, 0.0, 1.0)
    ramp = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)  # from rest, smoothly
    flexion_of_shoulder = ramp * (0.6 + 0.5 * np.sin(2 * np.pi * 0.4 * moving))
    abduction = ramp * 0.3 * np.sin(2 * np.pi * 0.23 * moving)
    elbow = 0.2 + ramp * 0.7 * (1 - np.cos(2 * np.pi * 0.31 * moving))
    upper = (Rotation.from_rotvec(np.outer(flexion_of_shoulder, [-1.0, 0.0, 0.0]))
             * Rotation.from_rotvec(np.outer(abduction, [0.0, 1.0, 0.0])) * HANGING)
    fore = upper * Rotation.from_rotvec(np.outer(elbow, [0.0, 0.0, 1.0]))
    upper_length = 0.29
    upper_place, fore_place = np.array([0.25, 0.01, 0.045]), np.array([0.21, -0.01, 0.035])
    upper_tilt = Rotation.from_euler("xyz", [0.3, 0.05, 0.06])  # roll, and 3 deg off
    fore_tilt = Rotation.from_euler("xyz", [-0.2, -0.04, 0.05])
    elbow_position = upper.apply([upper_length, 0.0, 0.0])
    positions = {"upper_arm": upper.apply(upper_place),
                 "forearm": elbow_position + fore.apply(fore_place)}
    sensors = {"upper_arm": upper * upper_tilt, "forearm": fore * fore_tilt}
    signals = {}
    for name in ("upper_arm", "forearm"):
        acceleration = np.gradient(np.gradient(positions[name], 1 / fs, axis=0), 1 / fs, axis=0)
        force = sensors[name].inv().apply(acceleration + GRAVITY)
        rows = slice(keep, -keep, keep)  # the differences' one-sided ends left out
        signals[name] = (from_rotation(sensors[name])[rows], force[rows],
                         _rates(sensors[name], fs)[rows])
    truth = {"shoulder_to_elbow": upper_tilt.inv().apply([upper_length, 0.0, 0.0]),
             "shoulder_to_sensor": upper_tilt.inv().apply(upper_place),
             "elbow_to_forearm_sensor": fore_tilt.inv().apply(fore_place),
             "flexion_axis": upper_tilt.inv().apply([0.0, 0.0, 1.0]),
             "forearm_flexion_axis": fore_tilt.inv().apply([0.0, 0.0, 1.0])}
    return signals, truth, fs / keep, int(round(still * fs / keep))


def test_levers_of_a_rigid_arm_are_where_its_sensors_sit():
    signals, truth, fs, start = _rigid_arm()
    (qu, fu, wu), (qf, ff, wf) = signals["upper_arm"], signals["forearm"]
    levers = lever_arms.fit_sensor_levers(qu, qf, fu, ff, wu, wf, fs, start)
    # noise-free signals: to a millimetre across the flexion axis (the forearm does not
    # pronate here, so every point of the flexion axis keeps the elbow's relation and the
    # levers are free along it)
    across = np.eye(3) - np.outer(truth["flexion_axis"], truth["flexion_axis"])
    fore_across = np.eye(3) - np.outer(truth["forearm_flexion_axis"],
                                       truth["forearm_flexion_axis"])
    assert_allclose(across @ levers.shoulder_to_elbow, across @ truth["shoulder_to_elbow"],
                    atol=1e-3)
    assert_allclose(levers.shoulder_to_sensor, truth["shoulder_to_sensor"], atol=1e-3)
    assert_allclose(fore_across @ levers.elbow_to_forearm_sensor,
                    fore_across @ truth["elbow_to_forearm_sensor"], atol=2e-3)
    found = lever_arms.in_plane_axis(levers, truth["flexion_axis"])
    bone = truth["shoulder_to_elbow"] / np.linalg.norm(truth["shoulder_to_elbow"])
    sensor_x = np.array([1.0, 0.0, 0.0])
    # the turn about the flexion axis made perpendicular to the sensor's x axis (the upper
    # arm's frame keeps its long axis: elbow_axes.upper_arm_frame), from that x axis to the
    # bone's projection on the plane of the turn
    normal = truth["flexion_axis"] - sensor_x * truth["flexion_axis"][0]
    normal /= np.linalg.norm(normal)
    expected = np.arctan2(np.cross(sensor_x, bone) @ normal, bone @ sensor_x)
    assert abs(expected) > np.deg2rad(2.5)  # the strap's tilt within the flexion plane
    assert found.refused == ""
    assert_allclose(found.turn, expected, atol=np.deg2rad(0.2))
    # the soft threshold: the turn less its credited error, towards 0
    credited = max(found.turn_sd, lever_arms.TURN_SD_FLOOR)
    assert_allclose(abs(found.used), abs(found.turn) - lever_arms.SHRINK * credited)
    # turned about that normal, the axis keeps the sensor x axis's lean off the flexion axis
    # (a real elbow's flexion axis is oblique to the humerus), shortened by the turn's cosine
    assert_allclose(found.axis @ truth["flexion_axis"],
                    np.cos(found.used) * truth["flexion_axis"][0], atol=1e-12)



def test_forearm_lever_covariance_is_the_priors_along_the_hinge_only():
    """Along the flexion axis the elbow's relation leaves the elbow levers to their priors
    (every point of a hinge's axis keeps it: the two levers share the shift, so each keeps
    about half its prior's variance); across it the motion fixes the forearm's lever to a
    small fraction of the prior (noise-free signals)."""
    signals, truth, fs, start = _rigid_arm()
    (qu, fu, wu), (qf, ff, wf) = signals["upper_arm"], signals["forearm"]
    levers = lever_arms.fit_sensor_levers(qu, qf, fu, ff, wu, wf, fs, start)
    covariance = levers.elbow_to_forearm_sensor_covariance
    assert_allclose(covariance, covariance.T)
    axis = truth["forearm_flexion_axis"]
    along = np.sqrt(axis @ covariance @ axis)
    assert 0.5 * lever_arms.ELBOW_LEVER_SPREAD < along < lever_arms.ELBOW_LEVER_SPREAD
    across = np.linalg.svd(np.eye(3) - np.outer(axis, axis))[0][:, :2]
    assert np.sqrt(np.linalg.eigvalsh(across.T @ covariance @ across).max()) < (
        0.05 * lever_arms.ELBOW_LEVER_SPREAD)

def _levers(line, sd):
    return lever_arms.SensorLevers(np.asarray(line, dtype=float), np.zeros(3), np.zeros(3),
                                   np.eye(3) * (sd * np.linalg.norm(line)) ** 2, 1000)


@pytest.mark.parametrize("line, sd, used, refused", [
    # within the strap's reach and well determined: shrunk by its credited error
    ([0.3, 0.3 * np.tan(np.deg2rad(3.0)), 0.0], np.deg2rad(0.5),
     np.deg2rad(3.0) - lever_arms.SHRINK * lever_arms.TURN_SD_FLOOR, ""),
    # smaller than its credited error: the sensor's x axis stays
    ([0.3, 0.3 * np.tan(np.deg2rad(1.0)), 0.0], np.deg2rad(0.5), 0.0, ""),
    ([0.3, 0.3 * np.tan(np.deg2rad(3.0)), 0.0], np.deg2rad(3.0), 0.0, "hardly swings"),
    ([0.3, 0.3 * np.tan(np.deg2rad(20.0)), 0.0], np.deg2rad(0.5), 0.0, "shoulder moved"),
    ([-0.3, 0.0, 0.0], np.deg2rad(0.5), 0.0, "points away"),
])
def test_in_plane_turn_is_taken_only_where_the_fit_shows_it(line, sd, used, refused):
    flexion_axis = np.array([0.0, 0.0, 1.0])
    found = lever_arms.in_plane_axis(_levers(line, sd), flexion_axis)
    assert (refused in found.refused) if refused else found.refused == ""
    assert_allclose(found.used, used, atol=1e-9)
    assert_allclose(found.axis, [np.cos(used), np.sin(used), 0.0], atol=1e-12)


@pytest.mark.parametrize("given, refused", [(0.29, False), (0.25, False), (0.22, True)])
def test_a_line_longer_than_the_upper_arm_is_refused(given, refused):
    # a shoulder that moves with the trunk lengthens the line (the real racing markers: 0.42
    # m against 0.22) and turns it; the scapula's protraction with each reach, by about 9 %
    line = [0.3, 0.3 * np.tan(np.deg2rad(3.0)), 0.0]
    found = lever_arms.in_plane_axis(_levers(line, np.deg2rad(0.3)), np.array([0.0, 0.0, 1.0]),
                                     upper_arm_length=given)
    assert ("shoulder moved" in found.refused) is refused
    assert (found.used == 0.0) is refused


def test_no_fit_keeps_the_sensor_axis():
    found = lever_arms.in_plane_axis(None, np.array([0.0, 0.6, 0.8]))
    assert found.used == 0.0 and "no lever fit" in found.refused
    assert_allclose(found.axis, [1.0, 0.0, 0.0])


def _tilted_session(task, tilt_deg, side="right", seed=3):
    """The simulator's idealised subject ``seed`` with the upper-arm strap tilted within the
    flexion plane by ``tilt_deg`` (the sensor's roll 0: its z axis is the flexion axis)."""
    geometry = random_geometry(np.random.default_rng(1000 + seed))
    mount = replace(geometry.upper_arm_sensor, roll=0.0, tilt=(0.0, np.deg2rad(tilt_deg)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate_task(task, replace(geometry, upper_arm_sensor=mount), fs=25.0,
                             seed=seed, optical=False, realism=Realism.ideal(), side=side)


def _tracked(session):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lengths = session.info["measured_lengths_m"]
        return track(session.imu, lengths["upper_arm_length"], lengths["forearm_length"])


def test_a_strap_tilted_in_the_flexion_plane_no_longer_offsets_flexion():
    session = _tilted_session("reaching", 4.0)
    result = _tracked(session)
    lever = result.info.upper_arm_lever
    assert result.info.upper_arm_axis == "accelerations"
    assert result.info.sidecar()["UpperArmAxisTurnDeg"] == pytest.approx(
        np.rad2deg(lever.used), abs=0.01)
    # the sensor's x axis turned 4 deg off the bone about the flexion axis: the bone found
    # within a degree of -4 deg from it, and the flexion error less than half the tilt
    # (measured: turn -4.55 deg, used -2.55; flexion 1.61 deg RMS, 4.14 with the sensor x axis)
    assert abs(np.rad2deg(lever.turn) + 4.0) < 1.0
    flexion = recording_errors(result, session.truth)["elbow_flexion_rms_deg"]
    assert flexion < 2.0


def test_shrugs_leave_the_sensor_axis():
    # the arm hangs: nothing swings the upper arm about the shoulder
    result = _tracked(_tilted_session("shrugging", 4.0))
    lever = result.info.upper_arm_lever
    assert lever is None or lever.used == 0.0
    assert result.info.upper_arm_axis == "sensor x axis"


def test_a_left_arm_finds_the_turn_of_its_mirror_image():
    right, left = (_tracked(_tilted_session("reaching", 4.0, side=side)).info.upper_arm_lever
                   for side in ("right", "left"))
    assert_allclose(left.turn, right.turn, atol=1e-6)
    assert_allclose(left.used, right.used, atol=1e-6)
