"""The elbow's flexion and pronation axes fitted to the motion."""

import warnings

import numpy as np
import numpy.testing as npt
import pytest
from scipy.spatial.transform import Rotation

from armtrack.core.rotations import from_rotation, quat_multiply
from armtrack.simulate import ArmGeometry, Realism, SensorMount, simulate_task
from armtrack.tracking import elbow_axes
from armtrack.tracking.pipeline import track

FS = 25.0
X_AXIS = np.array([1.0, 0.0, 0.0])
Z_AXIS = np.array([0.0, 0.0, 1.0])


def _angle_deg(a, b):
    return float(np.rad2deg(np.arccos(np.clip(a @ b, -1.0, 1.0))))


def _synthetic_arm(seconds=60.0, tilt_deg=(4.0, -3.0), heading_error_deg=0.0,
                   sliding=False, seed=0):
    """Sensor quaternions of an exact two-hinge elbow whose sensors are tilted off their
    bones: flexion about the upper arm's z, pronation about the forearm's x."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, 1.0 / FS)
    flexion = np.deg2rad(60.0) * (1.0 - np.cos(2.0 * np.pi * t / 4.0))
    pronation = np.deg2rad(50.0) * np.sin(2.0 * np.pi * t / 3.1)
    upper_segment = Rotation.from_euler("ZYX", np.column_stack([
        0.6 + 0.3 * np.sin(t / 5.0), 0.4 * np.sin(t / 7.0), 0.2 * np.cos(t / 3.0)]))
    fore_segment = upper_segment * Rotation.from_euler("z", flexion[:, None]) * Rotation.from_euler(
        "x", pronation[:, None])
    upper_mount = Rotation.from_euler("xyz", [0.9, np.deg2rad(tilt_deg[0]), 0.0])
    fore_mount = Rotation.from_euler("xyz", [-1.7, 0.0, np.deg2rad(tilt_deg[1])])
    if sliding:  # the forearm sensor slides about a varying axis: no fixed mounting
        wobble = Rotation.from_rotvec(np.deg2rad(6.0) * np.column_stack([
            np.zeros_like(t), np.sin(t / 2.3), np.cos(t / 1.7)]))
        fore_mount = wobble * fore_mount
    heading = Rotation.from_euler("z", np.deg2rad(heading_error_deg))
    upper = from_rotation(upper_segment * upper_mount)
    fore = from_rotation(heading * fore_segment * fore_mount)
    noise = rng.normal(scale=np.deg2rad(0.2), size=(len(t), 3))
    fore = quat_multiply(fore, from_rotation(Rotation.from_rotvec(noise)))
    # the axes in the sensor frames: sensor_from_segment = mount^-1
    flexion_axis = upper_mount.inv().apply(Z_AXIS)
    pronation_axis = (fore_mount.inv().apply(X_AXIS) if not sliding
                      else Rotation.from_euler("xyz", [-1.7, 0.0, np.deg2rad(tilt_deg[1])])
                      .inv().apply(X_AXIS))
    prior = Rotation.from_euler("x", 0.9).inv().apply(Z_AXIS)
    return upper, fore, flexion_axis, pronation_axis, prior


@pytest.mark.parametrize("heading_error_deg", [0.0, 6.0])
def test_axes_of_tilted_sensors_are_recovered(heading_error_deg):
    upper, fore, flexion_axis, pronation_axis, prior = _synthetic_arm(
        heading_error_deg=heading_error_deg)
    axes = elbow_axes.checked_elbow_axes(upper, fore, prior, X_AXIS, FS)
    # the assumed axes are 3-4 deg off; the fit is within a few tenths
    assert _angle_deg(prior, flexion_axis) > 3.0
    assert _angle_deg(axes.flexion_axis, flexion_axis) < 0.2
    assert _angle_deg(axes.pronation_axis, pronation_axis) < 0.2
    npt.assert_allclose(np.rad2deg(axes.heading), heading_error_deg, atol=0.1)
    assert axes.plausible
    assert axes.residual < 0.3 * axes.prior_residual


def test_exact_sensors_keep_their_axes():
    """Sensors exactly along their bones: the fit gains nothing and is not used."""
    upper, fore, _, _, prior = _synthetic_arm(tilt_deg=(0.0, 0.0))
    axes = elbow_axes.checked_elbow_axes(upper, fore, prior, X_AXIS, FS)
    assert not axes.plausible
    assert _angle_deg(axes.flexion_axis, prior) < 0.3


def test_a_sliding_sensor_is_not_fitted():
    """Skin sliding under the forearm sensor: no fixed axes explain the motion."""
    upper, fore, _, _, prior = _synthetic_arm(sliding=True)
    axes = elbow_axes.checked_elbow_axes(upper, fore, prior, X_AXIS, FS)
    assert not axes.plausible


def test_without_motion_the_assumed_axes_stay():
    upper, fore, _, _, prior = _synthetic_arm()
    still = slice(0, 3)  # fewer samples than a fit needs
    axes = elbow_axes.fit_elbow_axes(upper[still], fore[still], prior, X_AXIS, FS)
    npt.assert_array_equal(axes.flexion_axis, prior)
    npt.assert_array_equal(axes.pronation_axis, X_AXIS)


def test_strapped_off_the_bone_forearm_rotation_improves():
    """Simulated sensors tilted off their bones (about 4 deg): fitted axes make forearm
    rotation much closer to the truth than the sensor axes do (the benchmark's
    strap-tilt rows)."""
    geometry = ArmGeometry(upper_arm_sensor=SensorMount(0.025, 0.045, roll=0.9),
                           forearm_sensor=SensorMount(0.025, 0.03, roll=-1.7), facing=0.6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task("rotation", geometry, fs=FS, seed=3, optical=False,
                                realism=Realism.only("strap_tilt"))
        fitted = track(session.imu, geometry.upper_arm_length, geometry.forearm_length)
        assumed = track(session.imu, geometry.upper_arm_length, geometry.forearm_length,
                        fit_axes=False)
    truth = session.truth.forearm_rotation.to_numpy()

    def rms(result):
        return float(np.sqrt(np.mean((np.rad2deg(result.forearm_rotation) - truth) ** 2)))

    assert fitted.info.alignment == "elbow axes"
    assert assumed.info.alignment == "rolls"
    assert rms(fitted) < 0.5 * rms(assumed)
