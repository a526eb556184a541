"""Quaternion convention: scalar first, sensor to world; conversions tested against scipy."""

import numpy as np
import numpy.testing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from armtrack.core import rotations as r

finite = st.floats(-1, 1, allow_nan=False)
quats = arrays(float, (5, 4), elements=finite).filter(
    lambda q: np.all(np.linalg.norm(q, axis=1) > 0.1)).map(r.check_quaternions)


def test_scalar_first_boundary():
    q = np.array([np.cos(0.25), 0.0, 0.0, np.sin(0.25)])  # 0.5 rad about z
    rot = r.to_rotation(q)
    npt.assert_allclose(rot.as_rotvec(), [0, 0, 0.5], rtol=1e-05, atol=1e-08)
    npt.assert_allclose(rot.as_quat(), [0, 0, np.sin(0.25), np.cos(0.25)], rtol=1e-05, atol=1e-08)  # scipy: last
    npt.assert_allclose(r.from_rotation(rot), q, rtol=1e-05, atol=1e-08)
    # sensor to world: the sensor's x axis seen in the world
    npt.assert_allclose(r.quat_rotate(q, [1, 0, 0]), [np.cos(0.5), np.sin(0.5), 0], rtol=1e-05, atol=1e-08)


@settings(max_examples=50, deadline=None)
@given(quats, quats)
def test_product_and_rotate_match_scipy(p, q):
    prod = r.quat_multiply(p, q)
    expected = (r.to_rotation(p) * r.to_rotation(q)).as_matrix()
    npt.assert_allclose(r.to_rotation(prod).as_matrix(), expected, rtol=1e-05, atol=1e-09)
    v = np.arange(15.0).reshape(5, 3)
    npt.assert_allclose(r.quat_rotate(p, v), r.to_rotation(p).apply(v), rtol=1e-05, atol=1e-09)


def test_cumulative_product_equals_loop():
    rng = np.random.default_rng(1)
    steps = r.quat_from_rotvec(rng.normal(scale=0.3, size=(37, 3)))
    loop = [steps[0]]
    for s in steps[1:]:
        loop.append(r.quat_multiply(loop[-1], s))
    fast = r.quat_cumulative_product(steps)
    npt.assert_allclose(np.abs(np.sum(fast * np.array(loop), axis=1)), 1.0, rtol=1e-05, atol=1e-12)


def test_rotvec_and_twist():
    rv = np.array([[0.3, -0.2, 0.1], [0, 0, 0], [1e-14, 0, 0]])
    npt.assert_allclose(r.to_rotation(r.quat_from_rotvec(rv)).as_rotvec(), rv, rtol=1e-05, atol=1e-12)
    twist = Rotation.from_euler("x", 0.7) * Rotation.from_euler("z", 0.0)
    swing_twist = Rotation.from_euler("z", 0.4) * Rotation.from_euler("x", -1.1)
    npt.assert_allclose(r.twist_angle(r.from_rotation(twist), [1, 0, 0]), 0.7, rtol=1e-05, atol=1e-08)
    npt.assert_allclose(r.twist_angle(r.from_rotation(swing_twist), [1, 0, 0]), -1.1, rtol=1e-05, atol=1e-08)
    npt.assert_allclose(r.elementary_rotation(2, 0.3), Rotation.from_euler('z', 0.3).as_matrix(), rtol=1e-05, atol=1e-08)


def test_rotation_vector_and_inverse_turn_against_scipy():
    """The rate of a DeltaQ over its period and a world vector seen after the turn (what
    armtrack.io.xbus_consistency and orientation.rates_from_increments use)."""
    rotvec = np.array([0.02, -0.01, 0.03])
    q = r.from_rotation(Rotation.from_rotvec(rotvec))
    npt.assert_allclose(r.quat_to_rotvec(q) / 0.01, rotvec / 0.01, rtol=1e-12)
    npt.assert_allclose(r.quat_to_rotvec(-q), rotvec, rtol=1e-12)  # the same rotation
    npt.assert_array_equal(r.quat_to_rotvec(np.array([1.0, 0, 0, 0])) / 0.01, np.zeros(3))
    vector = np.array([20.0, -5.0, 40.0])
    npt.assert_allclose(r.quat_rotate(r.quat_conjugate(q), vector),
                        Rotation.from_rotvec(rotvec).inv().apply(vector), atol=1e-12)
    many = Rotation.random(200, random_state=4)
    npt.assert_allclose(r.quat_to_rotvec(r.from_rotation(many)), many.as_rotvec(), atol=1e-12)
    # inverse of quat_from_rotvec, and indifferent to a quaternion's scale (float32 DeltaQ)
    npt.assert_allclose(r.quat_to_rotvec(r.quat_from_rotvec(many.as_rotvec()) * 1.0001),
                        many.as_rotvec(), atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(quats)
def test_matrix_matches_scipy_and_the_axes(q):
    npt.assert_allclose(r.quat_matrix(q), r.to_rotation(q).as_matrix(), atol=1e-12)
    npt.assert_array_equal(r.quat_matrix(q),
                           np.stack([r.quat_axis(q, k) for k in range(3)], axis=-1))


@settings(max_examples=50, deadline=None)
@given(st.floats(-3.0, 3.0), st.floats(0.0, 2.5), st.floats(-np.pi, np.pi), st.floats(-2.0, 2.0))
def test_axial_twist_is_the_twist_of_a_swing_then_twist_pose(twist, elevation, plane, facing):
    """A segment posed as the simulator's arm is (scipy's rotations, not ours): facing
    about the vertical, hanging, swung about a horizontal axis, turned about its own x;
    its twist since the hanging start is the turn about x, whatever the swing."""
    hanging = Rotation.from_euler("z", facing) * Rotation.from_euler("y", np.pi / 2)
    swing = Rotation.from_rotvec(elevation * np.array([np.cos(plane), np.sin(plane), 0.0]))
    pose = swing * hanging * Rotation.from_euler("x", twist)
    measured = r.axial_twist(r.from_rotation(pose), r.from_rotation(hanging))
    npt.assert_allclose(r.wrap_angle(measured - twist), 0.0, atol=1e-9)


def test_axial_twist_is_undefined_pointing_straight_up():
    up = r.from_rotation(Rotation.from_euler("y", -np.pi / 2))  # x along +z
    hanging = r.from_rotation(Rotation.from_euler("y", np.pi / 2))
    assert np.isnan(r.axial_twist(up, hanging))
    npt.assert_allclose(r.quat_axis(r.hanging_frames(hanging), 0), [0.0, 0.0, -1.0], atol=1e-12)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_axis_turn_turns_about_its_axis(axis):
    expected = np.zeros((2, 3))
    expected[:, axis] = [0.3, -1.2]
    npt.assert_allclose(r.quat_to_rotvec(r.axis_turn(np.array([0.3, -1.2]), axis)), expected,
                        atol=1e-12)


def _unit_quaternions(n, seed=0):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


# the per-sample fast paths against the broadcasting versions: rotation to the bit (the same
# arithmetic), the rotation vector within rounding (math's functions instead of numpy's),
# down to angles near zero and pi
SMALL_AND_LARGE = [1e-14, 1e-9, 1e-4, 0.3, 2.0, np.pi - 1e-9]


def test_rotate_one_is_quat_rotate_to_the_bit():
    q = _unit_quaternions(200)
    v = np.random.default_rng(1).normal(size=(200, 3))
    one = np.array([r.quat_rotate_one(a, b) for a, b in zip(q, v, strict=True)])
    npt.assert_array_equal(one, r.quat_rotate(q, v))


@pytest.mark.parametrize("angle", SMALL_AND_LARGE)
def test_rotation_vector_one_equals_the_array_version(angle):
    axes = np.random.default_rng(2).normal(size=(50, 3))
    rotvec = angle * axes / np.linalg.norm(axes, axis=1, keepdims=True)
    q = r.quat_from_rotvec(rotvec)
    npt.assert_allclose([r.quat_from_rotvec_one(vector) for vector in rotvec], q, rtol=0, atol=1e-15)
    back = np.array([r.quat_to_rotvec_one(a) for a in q])
    npt.assert_allclose(back, r.quat_to_rotvec(q), rtol=1e-14, atol=1e-15)
    npt.assert_allclose(back, rotvec, rtol=1e-7, atol=1e-12)  # and the inverse
    # the other sign of the same rotation gives the same vector
    npt.assert_allclose([r.quat_to_rotvec_one(-a) for a in q], back, rtol=1e-14, atol=1e-15)
