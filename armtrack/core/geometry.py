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
    return _kabsch((s - sc).T @ (t - tc), sc, tc)


def _kabsch(cross: np.ndarray, sc: np.ndarray, tc: np.ndarray):
    """Rotation and translation from the cross-covariance (D, D) of the centred pairs and
    the centroids."""
    u, _, vt = np.linalg.svd(cross)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rotation = vt.T @ np.diag([1.0] * (len(sc) - 1) + [d]) @ u.T
    return rotation, tc - rotation @ sc


class RigidSums:
    """:func:`rigid_transform` of point pairs given block by block (a recording too long to
    hold): their count, sums and cross products, about the first pair (which keeps the
    sums' cancellation small).

    Parameters
    ----------
    dimensions : int
        D, 2 or 3.
    """

    def __init__(self, dimensions: int = 3):
        self.count = 0
        self.origin = None
        self.source = np.zeros(dimensions)
        self.target = np.zeros(dimensions)
        self.cross = np.zeros((dimensions, dimensions))

    def add(self, source: np.ndarray, target: np.ndarray) -> None:
        """Corresponding points (M, D); rows with NaN in either are ignored."""
        ok = np.all(np.isfinite(source), axis=1) & np.all(np.isfinite(target), axis=1)
        if not ok.any():
            return
        s, t = source[ok], target[ok]
        if self.origin is None:
            self.origin = (s[0].copy(), t[0].copy())
        s, t = s - self.origin[0], t - self.origin[1]
        self.count += len(s)
        self.source += s.sum(axis=0)
        self.target += t.sum(axis=0)
        self.cross += s.T @ t

    def transform(self) -> tuple[np.ndarray, np.ndarray]:
        """``target_from_source`` rotation (D, D) and translation (D,), as
        :func:`rigid_transform` of all the pairs gives them, to rounding."""
        if self.count < len(self.source):
            raise ValueError(f"need at least {len(self.source)} finite point pairs to fit a "
                             "rigid transform")
        sc, tc = self.source / self.count, self.target / self.count
        cross = self.cross - self.count * np.outer(sc, tc)
        return _kabsch(cross, sc + self.origin[0], tc + self.origin[1])


def apply_transform(points: np.ndarray, rotation: np.ndarray,
                    translation: np.ndarray) -> np.ndarray:
    """``points @ rotation.T + translation`` for points (N, D)."""
    return points @ rotation.T + translation


def circular_mean(angles: np.ndarray) -> float:
    """Mean direction (rad, in ``(-pi, pi]``) of angles (rad); NaN values are ignored."""
    angles = np.asarray(angles, dtype=float)
    return float(np.angle(np.mean(np.exp(1j * angles[np.isfinite(angles)]))))
