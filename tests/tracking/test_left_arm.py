"""Left arms: tracked as their mirror images (Wu et al. 2005), on the simulator's mirrored
sessions and on a left arm built from real markers (not by mirroring the right arm's IMUs)."""

import warnings

import numpy as np
import numpy.testing as npt
import pytest

from armtrack.core import mirror
from armtrack.core.errors import ArmtrackWarning
from armtrack.io.markers import mirror_markers, read_markers
from armtrack.reports.summary import recording_errors
from armtrack.simulate.arm import SensorMount
from armtrack.simulate.from_markers import landmark_labels, simulate_from_markers
from armtrack.simulate.realism import Realism
from armtrack.simulate.session import random_geometry, simulate_task
from armtrack.tracking import pipeline
from tests.conftest import shared


def _track(session, **options):
    lengths = session.info["measured_lengths_m"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return pipeline.track(session.imu, lengths["upper_arm_length"],
                              lengths["forearm_length"], **options)


@pytest.fixture(scope="module")
def racing():
    return read_markers(shared("human-motion", "kinematics_racing_full.c3d"))


@pytest.mark.parametrize("task", ["reaching", "shrugging"])
def test_left_session_scores_as_its_right_arm(task):
    """The simulator's left arm is the right arm's mirror image: the tracker, told which arm
    by the sidecar, gives the mirror image of the right arm's result, the same angles and
    the same errors against each truth."""
    geometry = random_geometry(np.random.default_rng(1001))
    sessions = {side: simulate_task(task, geometry, seed=1, duration=40.0, optical=False,
                                    realism=Realism.realistic(), side=side)
                for side in ("right", "left")}
    results = {side: _track(s) for side, s in sessions.items()}
    assert results["left"].info.side == "left" and results["right"].info.side == "right"
    for joint in ("wrist", "elbow", "shoulder"):
        npt.assert_allclose(mirror.mirror_positions(getattr(results["left"], joint)),
                            getattr(results["right"], joint), atol=1e-12, err_msg=joint)
    for angle in ("elbow_flexion", "forearm_rotation", "shoulder_angles"):
        npt.assert_allclose(getattr(results["left"], angle),
                            getattr(results["right"], angle), atol=1e-12, err_msg=angle)
    errors = {side: recording_errors(results[side], sessions[side].truth)
              for side in results}
    for metric, value in errors["right"].items():
        npt.assert_allclose(errors["left"][metric], value, rtol=1e-6, err_msg=metric)


def test_left_shoulder_angles_mean_what_the_right_ones_mean():
    """Reaching forward raises either arm in a plane of elevation near +90 deg (anterior, ISB)
    with a positive elevation; the left arm's wrist moves to the subject's left of its
    shoulder-elbow plane, the right arm's to the right."""
    geometry = random_geometry(np.random.default_rng(1002))
    for side in ("right", "left"):
        session = simulate_task("reaching", geometry, seed=2, duration=30.0, optical=False,
                                side=side)
        result = _track(session)
        truth = session.truth
        raised = (truth.shoulder_elevation > 60).to_numpy()
        assert raised.any()
        plane = np.rad2deg(result.shoulder_angles[raised, 0])
        npt.assert_allclose(np.median(plane), np.median(truth.shoulder_plane_of_elevation[
            raised]), atol=5.0, err_msg=side)
        assert 45 < np.median(plane) < 135, side
        assert np.all(np.rad2deg(result.shoulder_angles[raised, 1]) > 40), side


def test_a_recording_without_a_side_is_a_right_arm_with_a_warning():
    session = simulate_task("reaching", seed=3, duration=20.0, optical=False)
    session.imu.metadata.pop("TrackedArm")
    with pytest.warns(ArmtrackWarning, match="no arm named"):
        result = pipeline.track(session.imu, 0.3, 0.26)
    assert result.info.side == "right"


def test_left_arm_from_markers_is_the_right_arms_mirror_image(racing):
    """A left arm's segments built from mirrored markers (its own landmarks, not a mirrored
    IMU): the truth is the right arm's mirror image, with the same angles, and with the
    sensors unrolled its rate and specific force are the mirror of the right's."""
    mounts = (SensorMount(0.025, 0.045, 0.0), SensorMount(0.025, 0.03, 0.0))
    right = simulate_from_markers(racing, up="y", fs=100.0, seed=4, noise=0.0, mounts=mounts)
    left = simulate_from_markers(mirror_markers(racing, 0), side="left", up="y",
                                 labels=landmark_labels("right"), fs=100.0, seed=4, noise=0.0,
                                 mounts=mounts)
    # the lab's x is the world's y (y up): the mirror negates world y
    world = np.array([1.0, -1.0, 1.0])
    for joint in ("wrist", "elbow", "shoulder"):
        columns = [f"{joint}_{a}" for a in "xyz"]
        npt.assert_allclose(left.truth[columns].to_numpy(),
                            right.truth[columns].to_numpy() * world, atol=1e-6, err_msg=joint)
    for angle in ("elbow_flexion", "forearm_rotation"):
        npt.assert_allclose(left.truth[angle], right.truth[angle], atol=1e-6, err_msg=angle)
    for name in ("upper_arm", "forearm"):
        npt.assert_allclose(left.imu.points[name].gyr,
                            mirror.mirror_body_rates(right.imu.points[name].gyr), atol=1e-6)
        npt.assert_allclose(left.imu.points[name].acc,
                            mirror.mirror_body_vectors(right.imu.points[name].acc), atol=1e-6)


@pytest.mark.parametrize("told, rotation_within", [("left", 3.0), ("right", None)])
def test_left_arm_from_markers_tracked(racing, told, rotation_within):
    """Tracked as a left arm, the real movement's left arm is tracked as well as its right
    (benchmarks: flexion 0.3-0.9 deg, rotation 0.7-1.7 deg); told it is a right arm, the
    forearm rotation comes out with the wrong sign."""
    session = simulate_from_markers(mirror_markers(racing, 0), side="left", up="y",
                                    labels=landmark_labels("right"), fs=100.0, seed=0)
    errors = recording_errors(_track(session, side=told), session.truth)
    assert errors["elbow_flexion_rms_deg"] < 1.0
    if rotation_within is not None:
        assert errors["forearm_rotation_rms_deg"] < rotation_within
    else:
        assert errors["forearm_rotation_rms_deg"] > 50.0
