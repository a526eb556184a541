"""The sagittal mirror that turns a left arm into a right arm and back.

Wu et al. 2005 (ISB, part II, introduction) recommend mirroring a left shoulder's data in
the sagittal plane, after which every definition for the right side applies.  armtrack
does exactly that: a left arm's sensor signals are mirrored into those of a right arm, the
right-arm tracker runs unchanged, and its positions and orientations are mirrored back.
Joint angles keep their right-arm values, so they mean the same movement on either side
(elevation, plane of elevation, flexion, pronation).

Two reflections make the mirror:

- in the world, ``M = diag(-1, 1, 1)`` (the vertical plane through world y; gravity and an
  ENU field with no east component are unchanged, so the mirrored world is still z up);
- in each body frame, ``D = diag(1, -1, 1)`` (its x axis, the distal direction, is kept;
  flipping y keeps the frame right-handed).

A right-arm body frame ``R`` becomes ``M R D`` on the left arm: for a segment, x distal and z
lateral as on the right, y posterior in the start pose.  Vectors measured in a body frame
(specific force, field, DeltaV) map by ``D``; angular rates are pseudo-vectors and map by
``-D``; positions by ``M``.  Every map is its own inverse.
"""

from __future__ import annotations

import numpy as np

#: the world's reflection (x negated) and a body frame's (y negated)
WORLD_MIRROR = np.array([-1.0, 1.0, 1.0])
BODY_MIRROR = np.array([1.0, -1.0, 1.0])


def mirror_positions(points: np.ndarray) -> np.ndarray:
    """Positions (..., 3), m, world frame, mirrored by ``M``."""
    return np.asarray(points, dtype=float) * WORLD_MIRROR


def mirror_body_vectors(vectors: np.ndarray) -> np.ndarray:
    """Vectors (..., 3) in a body frame (specific force, magnetic field, DeltaV), mirrored by
    ``D``; units unchanged."""
    return np.asarray(vectors, dtype=float) * BODY_MIRROR


def mirror_body_rates(rates: np.ndarray) -> np.ndarray:
    """Angular rates (..., 3) in a body frame, mirrored: ``-D w`` (a rotation's sense flips
    in a mirror); units unchanged."""
    return np.asarray(rates, dtype=float) * -BODY_MIRROR


def mirror_increments(quat: np.ndarray) -> np.ndarray:
    """Orientation increments (..., 4) ``(w, x, y, z)`` within one body frame (DeltaQ),
    mirrored: ``D R D``, whose axis is ``-D`` times the original's."""
    q = np.array(quat, dtype=float)
    q[..., 1:] *= -BODY_MIRROR
    return q


def mirror_orientations(quat: np.ndarray) -> np.ndarray:
    """``world_from_body`` quaternions (..., 4) ``(w, x, y, z)`` mirrored: ``M R D``.

    ``M R D = (M R M) (M D)``: conjugating by a reflection keeps the angle and turns the axis
    into ``-M`` times itself, and ``M D = diag(-1, -1, 1)`` is a half turn about z, so the
    quaternion is ``(w, x, -y, -z) * (0, 0, 0, 1) = (z, -y, -x, w)``.
    """
    q = np.asarray(quat, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([z, -y, -x, w], axis=-1)
