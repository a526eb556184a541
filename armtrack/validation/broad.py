"""Benchmark helpers shared by ``tests/bench`` and the tests: BROAD's orientation metric."""

from __future__ import annotations

import numpy as np

from armtrack.core.geometry import circular_mean
from armtrack.core.rotations import quat_conjugate, quat_from_rotvec, quat_multiply
from armtrack.validation.metrics import orientation_errors


def remove_heading_offset(estimate: np.ndarray, reference: np.ndarray,
                          mask: np.ndarray) -> np.ndarray:
    """Estimate turned about the world vertical by the mean heading offset over ``mask``.

    The optical reference frame's heading is not magnetic north, so one constant heading
    offset between the frames is removed before errors are computed (as in BROAD's
    evaluation); quaternions (N, 4), ``mask`` (N,) bool.
    """
    diff = quat_multiply(estimate, quat_conjugate(reference))
    angle = 2.0 * np.arctan2(diff[:, 3], diff[:, 0])
    ok = mask & np.all(np.isfinite(diff), axis=1)
    offset = circular_mean(angle[ok])
    return quat_multiply(quat_from_rotvec(np.array([0.0, 0.0, -offset])), estimate)


def broad_errors(estimate: np.ndarray, reference: np.ndarray, movement: np.ndarray) -> dict:
    """Total, heading and inclination RMSE (deg) over the movement samples of a BROAD trial."""
    mask = movement & np.all(np.isfinite(reference), axis=1)
    aligned = remove_heading_offset(estimate, reference, mask)
    errors = orientation_errors(aligned[mask], reference[mask])
    return {k: float(np.rad2deg(np.sqrt(np.mean(v**2)))) for k, v in errors.items()}
