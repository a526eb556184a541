"""Joint kinematics against arms built independently with scipy's rotations."""

import numpy as np
import numpy.testing as npt
import pytest
from scipy.spatial.transform import Rotation

from armtrack.tracking.kinematics import elbow_constraint_misfit, elbow_flexion


def _scalar_first(rotation: Rotation) -> np.ndarray:
    return np.roll(rotation.as_quat(), 1, axis=-1)  # scipy is (x, y, z, w)


def _two_hinge_arm(out_of_plane_deg: float, n: int = 200, seed: int = 0):
    """Random upper-arm orientations; the forearm flexed about the upper arm's z and
    pronated about its own x, first tilted out of the flexion plane by ``out_of_plane``
    (towards +z)."""
    rng = np.random.default_rng(seed)
    upper = Rotation.random(n, random_state=seed)
    flexion = rng.uniform(0.0, np.deg2rad(150.0), n)
    pronation = rng.uniform(-np.pi / 2, np.pi / 2, n)
    tilt = Rotation.from_euler("y", -np.deg2rad(out_of_plane_deg) * np.ones((n, 1)))
    fore = (upper * Rotation.from_euler("z", flexion[:, None]) * tilt
            * Rotation.from_euler("x", pronation[:, None]))
    return _scalar_first(upper), _scalar_first(fore), flexion


@pytest.mark.parametrize("out_of_plane_deg", [0.0, 2.5, -7.0])
def test_the_misfit_is_the_forearm_out_of_the_flexion_plane(out_of_plane_deg):
    upper, fore, flexion = _two_hinge_arm(out_of_plane_deg)
    npt.assert_allclose(np.rad2deg(elbow_constraint_misfit(upper, fore)), out_of_plane_deg,
                        atol=1e-9)
    if out_of_plane_deg == 0.0:  # and flexion is the hinge's angle
        npt.assert_allclose(elbow_flexion(upper, fore), flexion, atol=1e-7)


@pytest.mark.parametrize(("hinge_deg", "flexion_deg", "twist_deg"),
                         [(0.0, 12.0, 0.0), (30.0, 32.1, -3.2), (90.0, 90.0, -12.0),
                          (120.0, 119.3, -20.6)])
def test_a_carrying_angle_in_the_angles_as_defined(hinge_deg, flexion_deg, twist_deg):
    """The README's figures: an elbow flexed by ``hinge_deg`` about the upper arm's flexion
    axis with a 12-deg carrying angle (the forearm turned out of the flexion plane, then
    not pronated at all) reads, in the project's definitions (the angle between the long
    axes; the swing-twist about the forearm's axis), the flexion and rotation given; ISB's
    joint coordinate system (Wu et al. 2005) would read ``hinge_deg`` and 0."""
    from armtrack.tracking.kinematics import forearm_rotation

    upper = np.array([[1.0, 0.0, 0.0, 0.0]])
    relative = Rotation.from_euler("ZY", [hinge_deg, 12.0], degrees=True)  # intrinsic
    fore = relative.as_quat()[None, [3, 0, 1, 2]]  # w, x, y, z
    npt.assert_allclose(np.rad2deg(elbow_flexion(upper, fore)), [flexion_deg], atol=0.05)
    npt.assert_allclose(np.rad2deg(forearm_rotation(upper, fore)), [twist_deg], atol=0.05)
