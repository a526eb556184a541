"""Error metrics: rigid alignment and the paper's per-axis statistics.

The paper aligns the two systems by a "direct 3-D coordinate transformation" and then
reports per axis the mean error, its S.D. and the RMS, averaged over x, y and z.
"""

from __future__ import annotations

import numpy as np

from armtrack.core.geometry import apply_transform, rigid_transform
from armtrack.core.rotations import quat_conjugate, quat_multiply


def axis_statistics(estimate: np.ndarray, reference: np.ndarray) -> dict[str, np.ndarray]:
    """Per-axis error statistics of ``estimate - reference`` ((N, D) arrays, NaN rows ignored).

    Returns
    -------
    dict
        ``mean``, ``sd`` (ddof 1), ``rms`` per axis (D,), and ``rms_3d`` (Euclidean RMS).
    """
    err = np.asarray(estimate, dtype=float) - np.asarray(reference, dtype=float)
    err = err[np.all(np.isfinite(err), axis=1)]
    return {"mean": err.mean(axis=0), "sd": err.std(axis=0, ddof=1),
            "rms": np.sqrt(np.mean(err**2, axis=0)),
            "rms_3d": float(np.sqrt(np.mean(np.sum(err**2, axis=1))))}


def aligned_position_errors(estimate: np.ndarray, reference: np.ndarray,
                            transform=None) -> dict:
    """Paper metric: per-axis RMS averaged over x, y, z after one rigid alignment.

    Parameters
    ----------
    estimate, reference : ndarray (N, 3)
        m.
    transform : tuple (rotation, translation), optional
        Alignment to use (e.g. fitted on another joint); fitted on these points otherwise.

    Returns
    -------
    dict
        ``rms`` (mean over axes of the per-axis RMS), ``rms_3d``, ``mean``, ``sd`` (averaged
        over axes) and the per-axis arrays under ``axes``.
    """
    rotation, translation = transform or rigid_transform(estimate, reference)
    stats = axis_statistics(apply_transform(estimate, rotation, translation), reference)
    return {"rms": float(stats["rms"].mean()), "rms_3d": stats["rms_3d"],
            "mean": float(stats["mean"].mean()), "sd": float(stats["sd"].mean()),
            "axes": stats}


def rms(x: np.ndarray) -> float:
    """Root mean square of the finite values."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x[np.isfinite(x)] ** 2)))


def orientation_errors(estimate: np.ndarray, reference: np.ndarray) -> dict[str, np.ndarray]:
    """Total, heading and inclination error angles (rad, (N,)) between quaternion series.

    Follows Laidig et al. (Data 2021, BROAD): with ``q_e = q_ref^-1 * q_est`` expressed in the
    world frame as ``q_est * q_ref^-1``, the heading error is the rotation about the vertical
    of that world-frame difference and the inclination error its remainder.
    """
    diff = quat_multiply(estimate, quat_conjugate(reference))  # world frame difference
    w = np.abs(diff[:, 0])
    total = 2.0 * np.arccos(np.clip(w, 0.0, 1.0))
    heading = 2.0 * np.arctan2(np.abs(diff[:, 3]), np.abs(diff[:, 0]))
    inclination = 2.0 * np.arccos(np.clip(np.sqrt(diff[:, 0] ** 2 + diff[:, 3] ** 2), 0, 1))
    return {"total": total, "heading": heading, "inclination": inclination}
