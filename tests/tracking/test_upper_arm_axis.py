"""The upper arm's long axis from the shoulder's internal/external rotation test
(armtrack.tracking.upper_arm_axis), carried by an axes calibration to the recordings made
with the same straps."""

import json
from dataclasses import asdict

import numpy as np
import numpy.testing as npt
import pytest

from armtrack.core.errors import ArmtrackError
from armtrack.simulate import SensorMount
from armtrack.simulate.session import mirrored_session
from armtrack.tracking.axes_calibration import AxesCalibration
from armtrack.tracking.pipeline import calibrate_axes, upper_arm_axis_of
from armtrack.tracking.upper_arm_axis import humeral_rotation_axis
from tests.tracking.test_axes_calibration import (
    _quiet,
    _subject_session,
    tracked_flexion_error,
)
from tests.tracking.test_elbow_axes import FS, X_AXIS, _angle_deg


def _bone_axis(session) -> np.ndarray:
    """The humerus's long axis in the upper-arm sensor's frame (a right arm's session)."""
    mount = SensorMount(**session.info["geometry"]["upper_arm_sensor"])
    return mount.segment_from_sensor().T @ X_AXIS


def test_the_humeral_rotation_test_shows_the_upper_arm_s_long_axis():
    # realistic: the strap 4.2 deg off the bone, the skin turning with 70 % of the humerus,
    # sway, drift; the skin turns about the bone's axis, so its rates still show that axis
    session = _subject_session("humeralrotation", 8)
    bone = _bone_axis(session)
    found = _quiet(upper_arm_axis_of, session.imu)
    assert _angle_deg(X_AXIS, bone) > 4.0
    assert _angle_deg(found.axis, bone) < 0.6  # measured 0.21 (the principal direction 0.36)
    assert found.refusal() is None
    assert np.rad2deg(found.sd) < 1.0  # what the calibration says of it


def test_a_left_arm_gives_its_mirror_image_s_axis():
    # tracked as its mirror image: the same axis as the right arm it mirrors, to rounding
    right = _subject_session("humeralrotation", 8)
    left = mirrored_session(right)
    npt.assert_allclose(_quiet(upper_arm_axis_of, left.imu).axis,
                        _quiet(upper_arm_axis_of, right.imu).axis, atol=1e-6)


@pytest.mark.parametrize("task, message", [
    ("rotation", "humerus hardly turns"),  # the forearm turns, the upper arm only sways
    ("reaching", "from the sensor's x axis"),  # one axis, the shoulder's flexion one
])
def test_a_recording_without_humeral_rotation_gives_no_upper_arm_axis(task, message):
    session = _subject_session(task, 8)
    session.imu.path = f"sub-01_task-{task}_tracksys-imu_motion.tsv"
    with pytest.raises(ArmtrackError, match=message) as error:
        _quiet(upper_arm_axis_of, session.imu)
    assert f"task-{task}" in str(error.value)


def test_rates_about_two_axes_are_refused():
    # the humerus turned about its axis and, as much, about another: no single axis
    t = np.arange(0, 20, 1 / FS)
    rate = np.zeros((len(t), 3))
    rate[int(2 * FS):, 0] = np.sin(2 * np.pi * 0.35 * t[int(2 * FS):])
    rate[int(2 * FS):, 1] = 0.8 * np.cos(2 * np.pi * 0.2 * t[int(2 * FS):])
    found = humeral_rotation_axis(rate, FS, int(2 * FS))
    assert "more than one axis" in found.refusal()
    rate[:, 1] *= 0.01  # nearly about x alone: found, and its uncertainty small
    biased = rate + [0.01, -0.02, 0.005]  # the gyro's bias, from the still start
    biased[10:20] = np.nan  # a gap in the start, another in the motion
    biased[200:230] = np.nan
    found = humeral_rotation_axis(biased, FS, int(2 * FS))
    assert found.refusal() is None
    assert _angle_deg(found.principal_axis, X_AXIS) < 0.1
    assert _angle_deg(found.axis, X_AXIS) < 0.25  # a swing fitted to the other axis's rate


@pytest.mark.parametrize("seed", [8, 7])  # a right arm and a left one
@pytest.mark.parametrize("task", ["reaching", "shrugging"])
def test_the_upper_arm_axis_removes_the_rest_of_a_strap_s_flexion_offset(seed, task):
    # a visit: the forearm rotation test and the humeral rotation test, then the task
    elbow_only = _quiet(calibrate_axes, _subject_session("rotation", seed).imu)
    both = _quiet(calibrate_axes, _subject_session("rotation", seed).imu,
                  humeral_rotation=_subject_session("humeralrotation", seed).imu)
    assert elbow_only.upper_arm_axis is None and both.upper_arm_axis is not None
    session = _subject_session(task, seed)
    errors = {}
    for label, axes in (("elbow axes", elbow_only), ("and upper arm", both)):
        errors[label], info = tracked_flexion_error(session, axes)
        assert info.upper_arm_axis == ("axes calibration" if axes is both else "sensor x axis")
    # measured (deg): seed 8 reaching 2.36 -> 0.30, shrugging 3.77 -> 0.34; seed 7 reaching
    # 1.53 -> 0.58, shrugging 3.25 -> 1.03
    assert errors["and upper arm"] < errors["elbow axes"]
    assert errors["and upper arm"] < 1.1


def test_an_axes_calibration_keeps_its_upper_arm_axis_through_json(tmp_path):
    calibration = _quiet(calibrate_axes, _subject_session("rotation", 8).imu,
                         humeral_rotation=_subject_session("humeralrotation", 8).imu)
    loaded = AxesCalibration.load(calibration.save(tmp_path / "axes.json"))
    assert loaded == calibration
    npt.assert_allclose(loaded.prior().upper_arm_axis, calibration.upper_arm_axis)
    # a calibration written before the field existed still loads, without the axis
    old = {k: v for k, v in asdict(calibration).items() if not k.startswith("upper_arm")}
    (tmp_path / "old.json").write_text(json.dumps(old))
    assert AxesCalibration.load(tmp_path / "old.json").prior().upper_arm_axis is None
    (tmp_path / "bad.json").write_text(json.dumps({**old, "upper_arm_axis": [1.0, 1.0, 0.0]}))
    with pytest.raises(ArmtrackError, match="upper_arm_axis is not a unit 3-vector"):
        AxesCalibration.load(tmp_path / "bad.json")


def test_a_humeral_rotation_of_another_subject_or_arm_is_refused():
    rotation = _subject_session("rotation", 8)
    humeral = _subject_session("humeralrotation", 8)
    rotation.imu.subject, humeral.imu.subject = "01", "02"
    with pytest.raises(ArmtrackError, match="of sub-02, the axes calibration of sub-01"):
        _quiet(calibrate_axes, rotation.imu, humeral_rotation=humeral.imu)
    left = mirrored_session(humeral)
    left.imu.metadata["TrackedArm"] = "left"
    with pytest.raises(ArmtrackError, match="left arm, the axes calibration of a right arm"):
        _quiet(upper_arm_axis_of, left.imu, side="right")


@pytest.mark.parametrize("coupling", [0.0, 0.02])
def test_a_swing_that_goes_with_the_rotation_is_taken_out(coupling):
    # an abduction of 2 % of the rotation tilts the rates' principal direction by about as
    # much as a strap (seed 8: 2.7 deg); the axis found is the bone's still (measured
    # 0.21 deg off without the abduction, 0.27 with it)
    session = _subject_session("humeralrotation", 8, abduction_coupling=coupling)
    assert session.info.get("abduction_coupling", 0.0) == coupling
    found = _quiet(upper_arm_axis_of, session.imu)
    bone = _bone_axis(session)
    assert found.refusal() is None  # nothing else in the recording shows the abduction
    if coupling:
        assert _angle_deg(found.principal_axis, bone) > 1.8
    assert _angle_deg(found.axis, bone) < 0.6
