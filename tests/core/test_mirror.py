"""The sagittal mirror (armtrack.core.mirror) against matrices and the physics of a sensor."""

import numpy as np
import numpy.testing as npt
import pytest
from scipy.spatial.transform import Rotation

from armtrack.core import mirror
from armtrack.core.rotations import from_rotation, to_rotation

WORLD = np.diag([-1.0, 1.0, 1.0])
BODY = np.diag([1.0, -1.0, 1.0])


@pytest.fixture
def quats():
    return from_rotation(Rotation.random(50, random_state=3))


def test_orientations_are_m_r_d(quats):
    expected = WORLD @ to_rotation(quats).as_matrix() @ BODY
    npt.assert_allclose(to_rotation(mirror.mirror_orientations(quats)).as_matrix(), expected,
                        atol=1e-12)


def test_increments_are_d_r_d(quats):
    expected = BODY @ to_rotation(quats).as_matrix() @ BODY
    npt.assert_allclose(to_rotation(mirror.mirror_increments(quats)).as_matrix(), expected,
                        atol=1e-12)


@pytest.mark.parametrize("function", [mirror.mirror_orientations, mirror.mirror_increments,
                                      mirror.mirror_positions, mirror.mirror_body_vectors,
                                      mirror.mirror_body_rates])
def test_every_map_is_its_own_inverse(function, quats):
    values = quats if function in (mirror.mirror_orientations, mirror.mirror_increments) \
        else quats[:, :3]
    npt.assert_array_equal(function(function(values)), values)


def test_mirrored_signals_are_what_the_mirrored_sensor_measures():
    """A sensor turning and moving: the mirror of its measured rate, specific force and field
    is what a sensor with orientation M R D at position M p measures in the mirrored world
    (the field's east component is 0, so the mirror keeps it)."""
    fs, n = 200.0, 400
    t = np.arange(n) / fs
    rotvec = np.column_stack([np.sin(2 * t), 0.5 * np.cos(3 * t), t])
    rotation = Rotation.from_rotvec(rotvec)
    position = np.column_stack([0.1 * np.sin(t), 0.2 * t**2, 0.05 * np.cos(4 * t)])
    gravity = np.array([0.0, 0.0, 9.81])
    field = np.array([0.0, 20.0, -45.0])

    def measured(rot, pos):
        matrices = rot.as_matrix()
        step = (rot[1:] * rot[:-1].inv()).as_rotvec() * fs  # world rate between samples
        body_rate = np.einsum("nji,nj->ni", matrices[:-1], step)
        accel = np.gradient(np.gradient(pos, 1 / fs, axis=0), 1 / fs, axis=0)
        force = np.einsum("nji,nj->ni", matrices, accel + gravity)
        return body_rate, force, np.einsum("nji,j->ni", matrices, field)

    rate, force, magnetic = measured(rotation, position)
    mirrored = Rotation.from_matrix(WORLD @ rotation.as_matrix() @ BODY)
    rate_m, force_m, magnetic_m = measured(mirrored, mirror.mirror_positions(position))
    npt.assert_allclose(mirror.mirror_body_rates(rate), rate_m, atol=1e-9)
    npt.assert_allclose(mirror.mirror_body_vectors(force), force_m, atol=1e-9)
    npt.assert_allclose(mirror.mirror_body_vectors(magnetic), magnetic_m, atol=1e-9)
