"""The elbow's flexion and pronation axes fitted to the motion."""

import warnings
from dataclasses import replace

import numpy as np
import numpy.testing as npt
import pytest
from scipy.spatial.transform import Rotation

from armtrack.core import rotations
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
                   sliding=False, seed=0, pronation_deg=50.0):
    """Sensor quaternions of an exact two-hinge elbow whose sensors are tilted off their
    bones: flexion about the upper arm's z, pronation about the forearm's x."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, 1.0 / FS)
    flexion = np.deg2rad(60.0) * (1.0 - np.cos(2.0 * np.pi * t / 4.0))
    pronation = np.deg2rad(pronation_deg) * np.sin(2.0 * np.pi * t / 3.1)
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


def _skin_lagging_arm(axial_deg=60.0, follow=0.7, seconds=60.0):
    """Sensor quaternions of an arm posed as swing-then-twist (scipy's rotations): the
    humerus swung from hanging and turned about its own axis by up to ``axial_deg``, the
    elbow bent 40-110 deg; the upper-arm sensor's skin turns with ``follow`` of the
    humerus's axial rotation."""
    t = np.arange(0.0, seconds, 1.0 / FS)
    axial = np.deg2rad(axial_deg) * np.sin(2.0 * np.pi * t / 5.3)
    elevation = 0.5 + 0.4 * np.sin(2.0 * np.pi * t / 7.1)
    plane = 0.8 * np.sin(2.0 * np.pi * t / 11.0)
    flexion = np.deg2rad(75.0 + 35.0 * np.sin(2.0 * np.pi * t / 3.7))
    pronation = np.deg2rad(40.0) * np.sin(2.0 * np.pi * t / 2.9)
    swing = Rotation.from_rotvec(elevation[:, None] * np.column_stack(
        [np.cos(plane), np.sin(plane), np.zeros_like(t)]))
    humerus = swing * Rotation.from_euler("y", np.pi / 2) * Rotation.from_euler("x", axial[:, None])
    skin = humerus * Rotation.from_euler("x", -(1.0 - follow) * axial[:, None])
    upper_mount = Rotation.from_euler("xyz", [0.9, np.deg2rad(3.0), 0.0])
    fore_mount = Rotation.from_euler("xyz", [-1.7, 0.0, np.deg2rad(-2.0)])
    fore = humerus * Rotation.from_euler("z", flexion[:, None]) * Rotation.from_euler("x", pronation[:, None])
    prior = Rotation.from_euler("x", 0.9).inv().apply(Z_AXIS)
    return from_rotation(skin * upper_mount), from_rotation(fore * fore_mount), prior


def _twist(upper):
    reference = upper[0] / np.linalg.norm(upper[0])
    return rotations.axial_twist(upper, reference)


@pytest.mark.parametrize("follow, used", [
    (0.7, 0.3 / 0.7),   # the simulator's skin: 0.43 rad missed per radian turned
    (0.5, 1.0),
    (0.95, 0.0),        # found (0.05) but below SKIN_TWIST_MIN: not used
    (1.0, 0.0),
    (1.2, 0.0),         # a sensor that turns further than its bone is not a skin's lag
])
def test_the_skin_lag_of_the_upper_arm_is_found(follow, used):
    """A skin that follows 70 % of the humerus's axial rotation misses 0.3/0.7 = 0.43 rad
    per radian the sensor turns; the fit finds it where the humerus rotates with the elbow
    bent, and uses it where it is a lag of at least SKIN_TWIST_MIN."""
    upper, fore, prior = _skin_lagging_arm(follow=follow)
    axes = elbow_axes.checked_elbow_axes(upper, fore, prior, X_AXIS, FS,
                                         upper_arm_twist=_twist(upper))
    assert axes.skin_twist_sd <= elbow_axes.SKIN_TWIST_MAX_SD
    npt.assert_allclose(axes.skin_twist, used, atol=0.01)



def test_the_fit_with_the_skin_lag_keeps_its_flexion_axis():
    """Where the lag is shown, the fit with it gives the flexion axis (the strap 3 deg off
    its bone in the flexion plane's normal direction): to a tenth of a degree on an exact
    arm, where the assumed axis is 3 deg off."""
    upper, fore, prior = _skin_lagging_arm()
    axes = elbow_axes.checked_elbow_axes(upper, fore, prior, X_AXIS, FS,
                                         upper_arm_twist=_twist(upper))
    true_axis = Rotation.from_euler("xyz", [0.9, np.deg2rad(3.0), 0.0]).inv().apply(Z_AXIS)
    assert axes.lag_flexion_axis is not None
    assert _angle_deg(axes.lag_flexion_axis, true_axis) < 0.15  # 0.14: the axes' angle fitted too
    assert _angle_deg(prior, true_axis) > 2.9

def test_without_humeral_rotation_the_skin_lag_is_not_fitted():
    """No axial rotation: the lag is undetermined, and the fit is the one without it."""
    upper, fore, prior = _skin_lagging_arm(axial_deg=0.0)
    with_twist = elbow_axes.checked_elbow_axes(upper, fore, prior, X_AXIS, FS,
                                               upper_arm_twist=_twist(upper))
    without = elbow_axes.checked_elbow_axes(upper, fore, prior, X_AXIS, FS)
    assert with_twist.skin_twist == 0.0 and with_twist.lag_flexion_axis is None
    npt.assert_array_equal(with_twist.flexion_axis, without.flexion_axis)
    npt.assert_array_equal(with_twist.pronation_axis, without.pronation_axis)
    assert with_twist.plausible == without.plausible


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


def _forearm_rotation_errors(task, seed, effect, *ways):
    """A simulated session of sensors tilted off their bones (about 4 deg) with one
    realistic ``effect``, tracked each of the ``ways`` (keyword arguments of ``track``):
    each result and its forearm rotation's RMS against the truth (deg)."""
    geometry = ArmGeometry(upper_arm_sensor=SensorMount(0.025, 0.045, roll=0.9),
                           forearm_sensor=SensorMount(0.025, 0.03, roll=-1.7), facing=0.6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task(task, geometry, fs=FS, seed=seed, optical=False,
                                realism=Realism.only(effect))
        results = [track(session.imu, geometry.upper_arm_length, geometry.forearm_length,
                         **options) for options in ways]
    truth = session.truth.forearm_rotation.to_numpy()
    return [(result, float(np.sqrt(np.mean((np.rad2deg(result.forearm_rotation) - truth)**2))))
            for result in results]


def test_strapped_off_the_bone_forearm_rotation_improves():
    """Simulated sensors tilted off their bones (about 4 deg): fitted axes make forearm
    rotation much closer to the truth than the sensor axes do (the benchmark's
    strap-tilt rows): 1.20 against 2.15 deg (the upper arm's frame keeps the sensor's x
    axis, tilt and all, since a real elbow's flexion axis is oblique to the humerus:
    made perpendicular to the flexion axis on this perpendicular hinge, 1.08)."""
    (fitted, fitted_rms), (assumed, assumed_rms) = _forearm_rotation_errors(
        "rotation", 3, "strap_tilt", {}, {"fit_axes": False})
    assert fitted.info.alignment == "elbow axes"
    assert assumed.info.alignment == "rolls"
    assert fitted_rms < 0.6 * assumed_rms


def test_forearm_rotation_drawing_a_circle_on_soft_tissue_improves():
    """Simulated soft tissue (the upper-arm skin follows 70 % of humeral rotation) while
    drawing a circle, where the humerus rotates with the elbow bent: the skin's lag is
    found and forearm rotation is closer to the truth than plain VQF's (the benchmark's
    circle and rectangle rows)."""
    (ours, ours_rms), (_, plain_rms) = _forearm_rotation_errors(
        "circle", 0, "soft_tissue", {}, {"method": "vqf"})
    npt.assert_allclose(ours.info.elbow_axes.skin_twist, 0.3 / 0.7, atol=0.05)
    assert ours_rms < 0.85 * plain_rms  # 8.8 against 11.2 deg



def test_drawing_a_circle_the_lag_fit_sets_the_upper_arms_flexion_axis():
    """A realistic circle (every effect): the elbow's fit is refused (the humerus turns
    under the skin with the elbow bent), and the flexion axis of its fit with the skin's lag
    sets the frames: nearer the truth (the hinge's axis, leaned by the carrying angle) than
    the rolls' axis, the wrist no worse than plain VQF's and the forearm's rotation much
    nearer the truth (the benchmark's circle rows)."""
    from armtrack.core.rotations import quat_rotate
    from armtrack.reports.summary import recording_errors
    from armtrack.simulate import random_geometry
    from armtrack.simulate.arm import flexion_axis_in_upper_arm
    from armtrack.tracking import calibration
    from armtrack.tracking.pipeline import LAG_ALIGNMENT

    geometry = random_geometry(np.random.default_rng(1000))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task("circle", geometry, fs=FS, seed=0, optical=False,
                                duration=40.0, realism=Realism.realistic(), side="right")
        lengths = session.info["measured_lengths_m"]
        ours, plain = (track(session.imu, lengths["upper_arm_length"],
                             lengths["forearm_length"], method=method)
                       for method in ("armtrack", "vqf"))
    info = ours.info
    assert not info.elbow_axes.plausible and info.alignment == LAG_ALIGNMENT
    simulated = session.info["geometry"]
    mount = SensorMount(**simulated["upper_arm_sensor"])
    hinge = flexion_axis_in_upper_arm(replace(geometry,
                                              carrying_angle=simulated["carrying_angle"]))
    true_axis = mount.segment_from_sensor().T @ hinge
    rolls_axis = quat_rotate(calibration.roll_quaternion(-info.upper_arm_roll), Z_AXIS)
    assert _angle_deg(info.elbow_axes.lag_flexion_axis, true_axis) < (
        0.6 * _angle_deg(rolls_axis, true_axis))  # 5.3 against 10.6 deg
    ours_errors, plain_errors = (recording_errors(result, session.truth)
                                 for result in (ours, plain))
    # wrist 0.48 against 0.56 cm, forearm rotation 3.5 against 10.2 deg
    assert ours_errors["wrist_rms_cm"] < 0.9 * plain_errors["wrist_rms_cm"]
    assert ours_errors["forearm_rotation_rms_deg"] < (
        0.5 * plain_errors["forearm_rotation_rms_deg"])


def test_the_skin_twist_holds_where_the_arm_points_straight_up():
    """The twist is undefined with the arm straight up: the row before's is kept."""
    from armtrack.tracking import calibration

    hanging = from_rotation(Rotation.from_euler("y", np.pi / 2))
    up = from_rotation(Rotation.from_euler("y", -np.pi / 2))
    turned = from_rotation(Rotation.from_euler("y", np.pi / 2) * Rotation.from_euler("x", 0.4))
    sensor = np.stack([hanging, turned, up, turned])
    calib = calibration.ArmCalibration(0.0, 0.0, "flexion", upper_arm_skin_twist=0.5,
                                       twist_reference=hanging)
    upper, _ = calibration.segments(sensor, sensor, calib)
    plain, _ = calibration.segments(sensor, sensor, calibration.ArmCalibration(0.0, 0.0, "flexion"))
    extra = rotations.quat_multiply(rotations.quat_conjugate(plain), upper)
    npt.assert_allclose(rotations.quat_to_rotvec(extra)[:, 0], [0.0, 0.2, 0.2, 0.2], atol=1e-12)


def _prior_turned(prior: np.ndarray, degrees: float) -> np.ndarray:
    """The flexion prior turned about the sensor's x axis (a roll calibration that far off)."""
    from armtrack.core.rotations import axis_turn, quat_rotate

    return quat_rotate(axis_turn(np.deg2rad(degrees), 0), prior)


@pytest.mark.parametrize("arm, prior_off_deg, samples, reason", [
    ({}, 0.0, None, ""),  # tilted sensors: the fit is used
    ({"tilt_deg": (0.0, 0.0)}, 0.0, None, "explain little more than the sensor axes"),
    ({"sliding": True}, 0.0, None, "two halves give axes"),
    ({}, 20.0, None, "lie up to 19.9"),  # 19.90 deg: the fit ends near the truth
    ({}, 0.0, 3, "found no axes"),
])
def test_a_refused_fit_says_why(arm, prior_off_deg, samples, reason):
    """The one line a user reads where the segment frames keep the sensor axes: the check
    the fit failed, with its number and limit; nothing where the fit is used."""
    upper, fore, _, _, prior = _synthetic_arm(**arm)
    rows = slice(0, samples)
    axes = elbow_axes.checked_elbow_axes(upper[rows], fore[rows],
                                         _prior_turned(prior, prior_off_deg), X_AXIS, FS)
    assert axes.plausible == (reason == "")
    if reason:
        assert reason in axes.refused and "\n" not in axes.refused
    else:
        assert axes.refused == ""
