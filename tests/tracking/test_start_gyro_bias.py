"""The static start's mean rate is each gyroscope's bias, taken off before VQF (armtrack only):
checked against the simulation's true rates, and where it matters, a bias that VQF's own rest
detection does not see."""

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from armtrack.core.errors import ArmtrackWarning
from armtrack.core.rotations import quat_conjugate, quat_multiply, quat_to_rotvec
from armtrack.simulate import random_geometry, simulate_task
from armtrack.tracking import calibration
from armtrack.tracking.pipeline import sensor_arrays, start_gyro_biases, track
from armtrack.validation.metrics import rms

FS = 100.0


@pytest.fixture(scope="module")
def biased_circle():
    """Circles with the sensor errors doubled: the forearm gyroscope's bias is 2.2 deg/s,
    above the 2 deg/s (bias included) below which VQF counts a sample as rest."""
    geometry = random_geometry(np.random.default_rng(1002))
    session = simulate_task("circle", geometry, fs=FS, noise=2.0, seed=2, optical=False,
                            duration=40.0)
    return geometry, session


def _tracked(session, geometry, method):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmtrackWarning)
        return track(session.imu, geometry.upper_arm_length, geometry.forearm_length, method)


def _true_start_bias(session, name: str) -> np.ndarray:
    """rad/s: the mean measured rate over the start window less the true rate there, the
    true rate from the simulation's sensor orientations (one step's turn over the step)."""
    rows = calibration.start_window_rows(FS)
    quat = session.truth[[f"{name}_q{c}" for c in "wxyz"]].to_numpy()[:rows + 1]
    true_rate = quat_to_rotvec(quat_multiply(quat_conjugate(quat[:-1]), quat[1:])) * FS
    return session.imu.points[name].gyr[:rows].mean(axis=0) - true_rate.mean(axis=0)


def _arrays(session):
    return {name: sensor_arrays(point, FS, "sim")[:3]
            for name, point in session.imu.points.items()}


def test_the_start_gives_each_bias_to_the_noise(biased_circle):
    _, session = biased_circle
    found = start_gyro_biases(_arrays(session), FS)
    assert set(found) == {"upper_arm", "forearm"}
    for name, bias in found.items():
        truth = _true_start_bias(session, name)
        # white noise of 0.1 deg/s/sqrt(Hz) averaged over 2 s: 0.07 deg/s per axis
        assert_allclose(np.rad2deg(bias), np.rad2deg(truth), atol=0.02, err_msg=name)
    assert np.rad2deg(np.linalg.norm(found["forearm"])) > 2.0  # beyond VQF's rest limit


def test_a_start_that_moves_gives_no_bias(biased_circle):
    _, session = biased_circle
    arrays = _arrays(session)
    acc, gyr, mag = arrays["forearm"]
    swung = gyr.copy()
    rows = calibration.start_window_rows(FS)
    swung[:rows, 1] += np.deg2rad(30.0) * np.sin(2 * np.pi * np.arange(rows) / FS)
    arrays["forearm"] = (acc, swung, mag)
    assert set(start_gyro_biases(arrays, FS)) == {"upper_arm"}


def test_taking_it_off_keeps_the_forearm_on_its_heading(biased_circle):
    # VQF estimates the bias in motion only about the horizontal axes: the rest turns the
    # forearm's heading, which its magnetometer corrects only slowly (plain VQF: forearm
    # rotation off by 10 deg RMS, the wrist by 1.1 cm)
    geometry, session = biased_circle
    default, plain = (_tracked(session, geometry, m) for m in ("armtrack", "vqf"))
    errors = {}
    for name, result in (("default", default), ("vqf", plain)):
        errors[name] = rms(np.rad2deg(result.forearm_rotation)
                           - session.truth.forearm_rotation.to_numpy())
    assert errors["vqf"] > 5.0
    assert errors["default"] < 1.5
    assert set(default.info.gyro_bias) == {"upper_arm", "forearm"}
    assert plain.info.gyro_bias == {}
    stated = default.sidecar()["StartGyroBiasDegPerS"]
    assert_allclose(stated["forearm"], np.rad2deg(np.linalg.norm(
        default.info.gyro_bias["forearm"])), atol=1e-3)
    assert "StartGyroBiasDegPerS" not in plain.sidecar()

