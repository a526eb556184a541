"""Rigid alignment and angle means (armtrack.core.geometry) against scipy's own."""

import numpy as np
import numpy.testing as npt
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import circmean

from armtrack.core.geometry import apply_transform, circular_mean, rigid_transform


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kabsch_matches_scipy_align_vectors(seed):
    rng = np.random.default_rng(seed)
    source = rng.normal(size=(50, 3))
    truth = Rotation.random(random_state=seed)
    target = truth.apply(source) + [0.1, -0.2, 0.3] + rng.normal(scale=1e-3, size=(50, 3))
    rotation, translation = rigid_transform(source, target)
    centred = target - target.mean(axis=0), source - source.mean(axis=0)
    theirs, _ = Rotation.align_vectors(*centred)
    npt.assert_allclose(rotation, theirs.as_matrix(), atol=1e-9)
    npt.assert_allclose(np.linalg.det(rotation), 1.0, atol=1e-12)
    npt.assert_allclose(apply_transform(source, rotation, translation), target, atol=5e-3)


def test_kabsch_in_the_plane_and_with_gaps():
    angle = 0.4
    rotation_2d = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    source = np.random.default_rng(3).normal(size=(20, 2))
    target = source @ rotation_2d.T + [1.0, 2.0]
    target[4] = np.nan  # rows with NaN are left out
    rotation, translation = rigid_transform(source, target)
    npt.assert_allclose(rotation, rotation_2d, atol=1e-12)
    npt.assert_allclose(translation, [1.0, 2.0], atol=1e-12)
    with pytest.raises(ValueError, match="finite point pairs"):
        rigid_transform(source[:1], target[:1])


@pytest.mark.parametrize("centre", [0.0, 3.0, -3.1])
def test_circular_mean_matches_scipy(centre):
    angles = centre + np.random.default_rng(4).normal(scale=0.3, size=200)
    expected = circmean(angles, high=np.pi, low=-np.pi)
    npt.assert_allclose(np.exp(1j * circular_mean(angles)), np.exp(1j * expected), atol=1e-12)
    npt.assert_allclose(circular_mean(np.append(angles, np.nan)), circular_mean(angles))
