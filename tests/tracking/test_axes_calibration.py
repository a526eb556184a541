"""The elbow's axes from a calibration recording, handed to the recordings made after it
with the same straps (armtrack.tracking.axes_calibration, elbow_axes.calibrated_elbow_axes)."""

import json
import warnings
from dataclasses import asdict

import numpy as np
import numpy.testing as npt
import pytest

from armtrack.core.errors import ArmtrackError
from armtrack.reports.summary import recording_errors
from armtrack.simulate import Realism, SensorMount, random_geometry, simulate_task
from armtrack.tracking import elbow_axes
from armtrack.tracking.axes_calibration import AxesCalibration
from armtrack.tracking.pipeline import calibrate_axes, track
from tests.tracking.test_elbow_axes import FS, X_AXIS, _angle_deg, _synthetic_arm


def _calibration_fit(**arm):
    upper, fore, flexion_axis, pronation_axis, prior = _synthetic_arm(**arm)
    fit = elbow_axes.checked_elbow_axes(upper, fore, prior, X_AXIS, FS)
    return fit, (upper, fore, flexion_axis, pronation_axis, prior)


def test_a_calibration_gives_the_forearm_axis_a_recording_without_pronation_cannot_show():
    calibration, _ = _calibration_fit()
    upper, fore, _, pronation_axis, prior = _synthetic_arm(pronation_deg=0.0, seed=1)
    alone = elbow_axes.checked_elbow_axes(upper, fore, prior, X_AXIS, FS)
    given = elbow_axes.calibrated_elbow_axes(upper, fore, calibration, FS)
    # alone, the forearm axis stays at the strap's direction, 3 deg off, in the flexion plane
    assert np.rad2deg(alone.pronation_axis_sd) > 2.0
    assert _angle_deg(alone.pronation_axis, pronation_axis) > 2.0
    assert _angle_deg(given.pronation_axis, pronation_axis) < 0.3
    assert given.plausible and given.origin == "calibration and recording"


def test_a_fit_far_from_its_calibration_falls_back_to_the_calibration_axes():
    calibration, _ = _calibration_fit()
    # a calibration 6 deg off the truth in its well-determined direction: the recording's
    # fit lands many standard deviations away, so the calibration's axes are held
    turned = elbow_axes._turned(calibration.pronation_axis,
                                elbow_axes._tangent_basis(calibration.pronation_axis),
                                np.deg2rad([6.0, 6.0]))
    wrong = elbow_axes.ElbowAxes(calibration.flexion_axis, turned, 0.0, 0.0, 0.01, 100,
                                 flexion_axis_covariance=calibration.flexion_axis_covariance,
                                 pronation_axis_covariance=calibration.pronation_axis_covariance)
    upper, fore, *_ = _synthetic_arm(seed=2)
    given = elbow_axes.calibrated_elbow_axes(upper, fore, wrong, FS)
    assert given.origin == "calibration"
    npt.assert_allclose(given.pronation_axis, turned, atol=1e-6)


def _subject_session(task, seed, **options):
    """The benchmark's subject ``seed`` (geometry 1000 + seed, odd seeds left arms): the
    same straps in every task of that seed (``options``: more of ``simulate_task``'s)."""
    geometry = random_geometry(np.random.default_rng(1000 + seed))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate_task(task, geometry, fs=FS, seed=seed, optical=False,
                             realism=Realism.realistic(),
                             side=("right", "left")[seed % 2], **options)


def _quiet(function, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return function(*args, **kwargs)


def tracked_flexion_error(session, axes) -> tuple[float, object]:
    """deg, RMS flexion error of a simulated session tracked with the axes calibration
    ``axes`` (None: without one), and the track's info."""
    lengths = session.info["measured_lengths_m"]
    result = _quiet(track, session.imu, lengths["upper_arm_length"],
                    lengths["forearm_length"], axes_calibration=axes)
    return recording_errors(result, session.truth)["elbow_flexion_rms_deg"], result.info


@pytest.mark.parametrize("seed", [8, 7])  # a right arm and a left one, straps 2-6 deg off
def test_axes_from_the_forearm_rotation_test_correct_flexion_in_reaching(seed):
    calibration = _quiet(calibrate_axes, _subject_session("rotation", seed).imu)
    reaching = _subject_session("reaching", seed)
    errors = {label: tracked_flexion_error(reaching, axes)[0]
              for label, axes in (("default", None), ("calibrated", calibration))}
    # measured: 4.6 -> 2.4 deg (seed 8), 4.2 -> 1.5 deg (seed 7); what is left is mostly the
    # upper-arm strap's tilt, which the humeral rotation test removes (test_upper_arm_axis)
    assert errors["calibrated"] < 0.6 * errors["default"]
    assert errors["calibrated"] < 2.5


def test_the_calibrated_forearm_axis_is_the_bone_s():
    session = _subject_session("rotation", 8)  # a right arm: sensor frames as simulated
    calibration = _quiet(calibrate_axes, session.imu)
    mount = SensorMount(**session.info["geometry"]["forearm_sensor"])
    bone = mount.segment_from_sensor().T @ X_AXIS
    assert _angle_deg(X_AXIS, bone) > 2.0  # the strap is off the bone ...
    assert _angle_deg(np.asarray(calibration.pronation_axis), bone) < 1.0  # ... found
    assert calibration.axis_sd_deg[1] < 1.5


def test_a_recording_without_forearm_rotation_is_refused_as_a_calibration():
    session = _subject_session("reaching", 8)
    session.imu.path = "sub-01_task-reaching_tracksys-imu_motion.tsv"
    with pytest.raises(ArmtrackError, match="forearm hardly rotates") as error:
        _quiet(calibrate_axes, session.imu)
    assert "sub-01_task-reaching" in str(error.value)


def _saved(tmp_path, **changes):
    """An axes calibration, and its JSON with ``changes`` written to a file."""
    calibration, _ = _calibration_fit()
    axes = AxesCalibration.of(calibration, side="right", subject="01", source="cal.tsv",
                              sampling_frequency=FS)
    path = tmp_path / "axes.json"
    path.write_text(json.dumps({**asdict(axes), **changes}))
    return axes, path


def test_an_axes_calibration_round_trips_through_json(tmp_path):
    axes, _ = _saved(tmp_path)
    path = axes.save(tmp_path / "saved" / "axes.json")
    loaded = AxesCalibration.load(path)
    assert loaded == axes
    prior = loaded.prior()
    npt.assert_allclose(prior.pronation_axis, axes.pronation_axis)
    npt.assert_allclose(prior.flexion_axis_covariance, axes.flexion_axis_covariance)
    with pytest.raises(ArmtrackError, match="exists already"):
        axes.save(path)


@pytest.mark.parametrize("changes, message", [
    ({"format": "armtrack-lambda/2"}, "not an armtrack axes calibration"),
    ({"pronation_axis": [1.0, 1.0, 0.0]}, "not a unit 3-vector"),
    ({"flexion_axis_covariance": [[1.0, 0.0], [0.0, 1.0]]}, "not a symmetric 3 x 3"),
    ({"side": "both"}, "not right or left"),
    ({"unknown": 1}, "malformed"),
])
def test_a_malformed_axes_calibration_is_refused_naming_the_file(tmp_path, changes, message):
    _, path = _saved(tmp_path, **changes)
    with pytest.raises(ArmtrackError, match=message) as error:
        AxesCalibration.load(path)
    assert str(path) in str(error.value)


def test_an_axes_calibration_of_another_subject_or_arm_is_refused(tmp_path):
    axes, _ = _saved(tmp_path)
    axes.check_applies("01", "right", "rec.tsv")
    axes.check_applies(None, "right", "rec.tsv")  # a recording outside BIDS names no one
    with pytest.raises(ArmtrackError, match="of sub-01, the recording of sub-02"):
        axes.check_applies("02", "right", "rec.tsv")
    with pytest.raises(ArmtrackError, match="right arm, the recording of a left arm"):
        axes.check_applies("01", "left", "rec.tsv")
