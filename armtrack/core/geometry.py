"""Rigid alignment of point sets and means of angles: shared by tracking and validation."""

from __future__ import annotations

import numpy as np


def rigid_transform(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rotation and translation with ``target ~ source @ R.T + t`` (Kabsch).

    Parameters
    ----------
    source, target : ndarray (N, D)
        Corresponding points (D = 2 or 3); rows with NaN in either are ignored.

    Returns
    -------
    rotation : ndarray (D, D)
        Proper rotation (det +1), ``target_from_source``.
    translation : ndarray (D,)

    References
    ----------
    W. Kabsch, Acta Cryst. A32 (1976) 922-923.
    """
    source, target = np.asarray(source, dtype=float), np.asarray(target, dtype=float)
    ok = np.all(np.isfinite(source), axis=1) & np.all(np.isfinite(target), axis=1)
    if ok.sum() < source.shape[1]:
        raise ValueError(f"need at least {source.shape[1]} finite point pairs to fit a rigid "
                         "transform")
    s, t = source[ok], target[ok]
    sc, tc = s.mean(axis=0), t.mean(axis=0)
    u, _, vt = np.linalg.svd((s - sc).T @ (t - tc))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rotation = vt.T @ np.diag([1.0] * (source.shape[1] - 1) + [d]) @ u.T
    return rotation, tc - rotation @ sc


def apply_transform(points: np.ndarray, rotation: np.ndarray,
                    translation: np.ndarray) -> np.ndarray:
    """``points @ rotation.T + translation`` for points (N, D)."""
    return points @ rotation.T + translation


def circular_mean(angles: np.ndarray) -> float:
    """Mean direction (rad, in ``(-pi, pi]``) of angles (rad); NaN values are ignored."""
    angles = np.asarray(angles, dtype=float)
    return float(np.angle(np.mean(np.exp(1j * angles[np.isfinite(angles)]))))
