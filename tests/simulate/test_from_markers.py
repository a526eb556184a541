"""Two IMUs synthesised from real optical arm markers (armtrack.simulate.from_markers), on the
wheelchair-racing capture in ../shared/data/human-motion (right arm, 70 Hz, y up)."""

import warnings

import numpy as np
import numpy.testing as npt
import pytest

from armtrack.cli import main
from armtrack.core.rotations import quat_cumulative_product
from armtrack.io.markers import read_markers
from armtrack.simulate.from_markers import (
    CALIBRATION_POSE,
    START_STILL,
    simulate_from_markers,
    world_from_lab,
)
from armtrack.tracking.pipeline import track
from tests.conftest import shared


@pytest.fixture(scope="module")
def racing():
    return read_markers(shared("human-motion", "kinematics_racing_full.c3d"))


@pytest.fixture(scope="module")
def session(racing):
    return simulate_from_markers(racing, up="y", fs=100.0, seed=1)


def test_lab_axes_to_z_up():
    rotation = world_from_lab("y")
    npt.assert_allclose(rotation @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])
    npt.assert_allclose(np.linalg.det(rotation), 1.0)
    npt.assert_allclose(world_from_lab("-x") @ [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0])


def test_truth_is_the_recorded_movement(session):
    """The file's own description: elbow 73-172 deg included angle, i.e. flexion 8-107 deg,
    during the 10 s recorded; the calibration pose before it is straight and still."""
    t = session.truth
    recorded = (t.time > START_STILL + 1.0).to_numpy()
    assert 5.0 < t.elbow_flexion[recorded].min() < 11.0
    assert 104.0 < t.elbow_flexion[recorded].max() < 110.0
    npt.assert_allclose(t.elbow_flexion[t.time < CALIBRATION_POSE], 0.0, atol=1e-6)
    lengths = session.info["measured_lengths_m"]
    assert 0.18 < lengths["upper_arm_length"] < 0.34 and 0.2 < lengths["forearm_length"] < 0.3


def test_sensor_signals_agree_with_the_sensor_orientation(racing):
    """Noise-free: at rest the accelerometer reads gravity in the sensor frame, and the
    increments compose to the orientation the truth gives."""
    s = simulate_from_markers(racing, up="y", fs=100.0, seed=2, noise=0.0)
    for name in ("upper_arm", "forearm"):
        quat = s.truth[[f"{name}_q{c}" for c in "wxyz"]].to_numpy()
        point = s.imu.points[name]
        # to the accelerometer's resolution (32 g / 2^16)
        npt.assert_allclose(np.linalg.norm(point.acc[:100], axis=1), 9.81, atol=0.005)
        composed = quat_cumulative_product(np.vstack([quat[:1], point.delta_q[1:]]))
        npt.assert_allclose(np.abs(np.sum(composed * quat, axis=1)), 1.0, atol=1e-8)


@pytest.mark.parametrize("method, flexion_limit, rotation_limit",
                         [("vqf", 1.5, 2.5), ("armtrack", 1.5, 2.5)])
def test_tracking_real_motion(session, method, flexion_limit, rotation_limit):
    """Elbow angles within a couple of degrees on a real elbow (not a hinge); the limits are
    near what is measured over 5 seeds (reports/benchmarks.md, human motion)."""
    lengths = session.info["measured_lengths_m"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = track(session.imu, lengths["upper_arm_length"], lengths["forearm_length"],
                       method)
    t = session.truth
    flexion = np.sqrt(np.mean((np.rad2deg(result.elbow_flexion) - t.elbow_flexion) ** 2))
    rotation = np.sqrt(np.mean((np.rad2deg(result.forearm_rotation) - t.forearm_rotation)
                               ** 2))
    assert flexion < flexion_limit and rotation < rotation_limit


def test_a_real_elbow_is_no_pair_of_perpendicular_axes(session):
    """The README's limitation, as it stands: on the racing capture's real elbow (exact
    straps: the sensors' x axes on the bones) the elbow's fit, which takes its two axes as
    perpendicular, lands far from the sensor axes and is refused, so the segment frames are
    the sensor axes'.  A fit that models the carrying angle should make this fail, and the
    README's sentence change with it."""
    lengths = session.info["measured_lengths_m"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = track(session.imu, lengths["upper_arm_length"], lengths["forearm_length"])
    assert result.info.alignment == "rolls"
    assert result.info.alignment_refused.startswith("the fitted axes lie up to ")
    off = float(result.info.alignment_refused.split("up to ")[1].split(" deg")[0])
    assert off > 15.0  # far beyond a strap's few degrees (the check's bound: 8.6)


def test_cli_writes_a_dataset_and_refuses_bad_labels(tmp_path, capsys):
    c3d = str(shared("human-motion", "kinematics_racing_full.c3d"))
    assert main(["simulate", "--from-markers", c3d, "--up", "y", "--out",
                 str(tmp_path / "ds")]) == 0
    assert (tmp_path / "ds" / "sub-01" / "motion"
            / "sub-01_task-markers_tracksys-imu_motion.tsv").exists()
    assert main(["simulate", "--from-markers", c3d, "--labels", "acromion=Nope", "--out",
                 str(tmp_path / "other")]) == 2
    assert "no marker for acromion (Nope)" in capsys.readouterr().err
