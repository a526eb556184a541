"""Quaternion and rotation helpers: the one convention of armtrack.

Every quaternion in armtrack's files and public APIs is scalar first, ``(w, x, y, z)``, and
maps a vector from the frame it belongs to into the world frame (``world_from_sensor``):
``v_world = q * v_sensor * conj(q)``.  scipy's :class:`~scipy.spatial.transform.Rotation`
is scalar last; convert only through :func:`to_rotation` and :func:`from_rotation`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # scipy.spatial is imported where it is used: it costs start-up time
    from scipy.spatial.transform import Rotation

__all__ = [
    "check_quaternions",
    "to_rotation",
    "from_rotation",
    "quat_multiply",
    "quat_conjugate",
    "quat_rotate",
    "quat_rotate_one",
    "quat_axis",
    "quat_from_rotvec",
    "quat_to_rotvec",
    "quat_from_rotvec_one",
    "quat_to_rotvec_one",
    "quat_cumulative_product",
    "twist_angle",
    "wrap_angle",
    "elementary_rotation",
    "skew",
]


def check_quaternions(quat: np.ndarray) -> np.ndarray:
    """Validate and normalise quaternions.

    Parameters
    ----------
    quat : array_like, shape (..., 4)
        Quaternions ``(w, x, y, z)``.

    Returns
    -------
    ndarray, shape (..., 4)
        Unit quaternions, float64.
    """
    q = np.asarray(quat, dtype=float)
    if q.shape[-1] != 4:
        raise ValueError(f"quaternions need a last axis of length 4, got shape {q.shape}")
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm == 0) or not np.all(np.isfinite(norm)):
        raise ValueError("quaternions must be finite and non-zero")
    return q / norm


def to_rotation(quat: np.ndarray) -> Rotation:
    """scipy Rotation from scalar-first quaternions ``(w, x, y, z)``, shape (..., 4)."""
    from scipy.spatial.transform import Rotation

    q = np.asarray(quat, dtype=float)
    return Rotation.from_quat(q[..., [1, 2, 3, 0]])


def from_rotation(rotation: Rotation) -> np.ndarray:
    """Scalar-first quaternions ``(w, x, y, z)``, shape (..., 4), from a scipy Rotation.

    The sign is chosen with ``w >= 0``.
    """
    q = np.atleast_1d(rotation.as_quat())[..., [3, 0, 1, 2]]
    return np.where(q[..., :1] < 0, -q, q)


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p * q`` of scalar-first quaternions, broadcasting over (..., 4)."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(np.broadcast_shapes(p.shape, q.shape))
    out[..., 0] = pw * qw - px * qx - py * qy - pz * qz
    out[..., 1] = pw * qx + px * qw + py * qz - pz * qy
    out[..., 2] = pw * qy - px * qz + py * qw + pz * qx
    out[..., 3] = pw * qz + px * qy - py * qx + pz * qw
    return out


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (inverse for unit quaternions), shape (..., 4)."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4): ``q v q*``."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    # v + 2w (u x v) + 2 u x (u x v), written out: np.cross is slow on long arrays
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    out = np.empty(np.broadcast_shapes(q.shape[:-1] + (3,), v.shape))
    out[..., 0] = vx + w * tx + y * tz - z * ty
    out[..., 1] = vy + w * ty + z * tx - x * tz
    out[..., 2] = vz + w * tz + x * ty - y * tx
    return out


def quat_rotate_one(q, v) -> tuple[float, float, float]:
    """:func:`quat_rotate` of one vector (3,) by one unit quaternion (4,), to the bit, in
    Python floats: a per-sample loop (a streaming check) pays numpy's call overhead on
    every small array otherwise."""
    w, x, y, z = (float(c) for c in q)
    vx, vy, vz = (float(c) for c in v)
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    return (vx + w * tx + y * tz - z * ty, vy + w * ty + z * tx - x * tz,
            vz + w * tz + x * ty - y * tx)


def quat_to_rotvec_one(q) -> tuple[float, float, float]:
    """:func:`quat_to_rotvec` of one unit quaternion (4,), in Python floats (``math``'s
    functions: equal to the array version within a few units in the last place)."""
    w, x, y, z = (float(c) for c in q)
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    norm = math.sqrt(x * x + y * y + z * z)
    scale = 2.0 * math.atan2(norm, w) / norm if norm > 1e-12 else 2.0 / max(w, 1e-12)
    return x * scale, y * scale, z * scale


def quat_from_rotvec_one(rotvec) -> tuple[float, float, float, float]:
    """:func:`quat_from_rotvec` of one rotation vector (3,) rad, in Python floats (equal
    to the array version within a few units in the last place)."""
    x, y, z = (float(c) for c in rotvec)
    angle = math.sqrt(x * x + y * y + z * z)
    half = 0.5 * angle
    scale = math.sin(half) / angle if angle > 1e-12 else 0.5
    return math.cos(half), x * scale, y * scale, z * scale


def quat_axis(q: np.ndarray, axis: int) -> np.ndarray:
    """Column ``axis`` (0 x, 1 y, 2 z) of the rotation matrix of ``q`` (..., 4): (..., 3).

    The frame's own axis seen in the world; cheaper than rotating a unit vector.
    """
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    if axis == 0:
        cols = (1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y))
    elif axis == 1:
        cols = (2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x))
    elif axis == 2:
        cols = (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))
    else:
        raise ValueError("axis must be 0, 1 or 2")
    return np.stack(cols, axis=-1)


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4): column ``k`` is
    :func:`quat_axis` ``(q, k)``, to the bit, written once instead of stacked."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0], out[..., 1, 0], out[..., 2, 0] = (
        1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y))
    out[..., 0, 1], out[..., 1, 1], out[..., 2, 1] = (
        2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x))
    out[..., 0, 2], out[..., 1, 2], out[..., 2, 2] = (
        2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))
    return out


def quat_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) from rotation vectors (..., 3) in rad (axis times angle)."""
    rv = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(rv, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(half)/angle, with its limit 1/2 near zero
    scale = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([np.cos(half), rv * scale], axis=-1)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3), rad (axis times angle, the angle in [0, pi]), of unit
    quaternions (..., 4) ``(w, x, y, z)``; the inverse of :func:`quat_from_rotvec`."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0, -q, q)  # the same rotation with w >= 0: angle <= pi
    vector = q[..., 1:]
    norm = np.linalg.norm(vector, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(norm, q[..., :1])
    # angle / norm, with its limit 2 / w near zero
    scale = np.where(norm > 1e-12, angle / np.where(norm > 1e-12, norm, 1.0),
                     2.0 / np.maximum(q[..., :1], 1e-12))
    return vector * scale


def quat_cumulative_product(q: np.ndarray, block: int = 64) -> np.ndarray:
    """Running product ``q[0] * q[1] * ... * q[k]`` for every k, shape (N, 4).

    A blocked log-depth scan: a Hillis-Steele scan inside blocks of ``block`` samples
    (``log2(block)`` vectorised passes), the blocks' totals scanned the same way, then one
    pass applying each block's prefix; no Python loop over samples.  The result is
    renormalised.
    """
    out = np.array(q, dtype=float, copy=True)
    n = len(out)
    if n <= block:
        shift = 1
        while shift < n:
            out[shift:] = quat_multiply(out[:-shift], out[shift:])
            shift *= 2
        return out / np.linalg.norm(out, axis=-1, keepdims=True)
    pad = (-n) % block
    blocks = np.concatenate([out, np.tile([1.0, 0.0, 0.0, 0.0], (pad, 1))]).reshape(
        -1, block, 4)
    shift = 1
    while shift < block:
        blocks[:, shift:] = quat_multiply(blocks[:, :-shift], blocks[:, shift:])
        shift *= 2
    prefix = quat_cumulative_product(blocks[:-1, -1], block)
    blocks[1:] = quat_multiply(prefix[:, None, :], blocks[1:])
    out = blocks.reshape(-1, 4)[:n]
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def twist_angle(q: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Angle (rad) of the twist of ``q`` about a unit ``axis`` (swing-twist decomposition).

    Parameters
    ----------
    q : ndarray, shape (..., 4)
        Unit quaternions ``(w, x, y, z)``.
    axis : ndarray, shape (3,)
        Unit twist axis, in the frame the rotation is expressed in.

    Returns
    -------
    ndarray, shape (...)
        Twist angle in ``[-pi, pi)``.
    """
    q = np.asarray(q, dtype=float)
    projection = q[..., 1:] @ np.asarray(axis, dtype=float)
    angle = 2.0 * np.arctan2(projection, q[..., 0])
    return wrap_angle(angle)


def hanging_frames(q: np.ndarray) -> np.ndarray:
    """Frames ``q`` (..., 4) turned by the shortest rotation that takes their x axis to the
    downward vertical (world -z): all then share that axis and differ by a turn about it
    alone, their twist.  Where x points straight up the shortest rotation is undefined:
    those rows are NaN."""
    q = np.asarray(q, dtype=float)
    x = quat_axis(q, 0)
    # the shortest rotation from x to -z: (1 + x . (-z), x cross (-z)), normalised
    swing = np.stack([1.0 - x[..., 2], -x[..., 1], x[..., 0], np.zeros(x.shape[:-1])], axis=-1)
    norm = np.linalg.norm(swing, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        swing = np.where(norm > 1e-9, swing / norm, np.nan)
    return quat_multiply(swing, q)


def axial_twist(q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Turn (rad, (...,) in [-pi, pi)) of frames ``q`` (..., 4) about their own x axis since
    a ``reference`` frame (4,), once the swing of that axis is taken out: the angle of
    ``hanging(reference)^-1 hanging(q)`` about x (:func:`hanging_frames`).  For a segment
    whose x is its long axis and whose reference hangs, this is the axial rotation of a
    swing-then-twist description of its pose; NaN where x points straight up."""
    relative = quat_multiply(quat_conjugate(hanging_frames(reference)), hanging_frames(q))
    return wrap_angle(2.0 * np.arctan2(relative[..., 1], relative[..., 0]))


def axis_turn(angle, axis: int) -> np.ndarray:
    """Quaternions (..., 4) of turns by ``angle`` (rad, scalar or (...,)) about the frame's
    own axis ``axis`` (0 x, 1 y, 2 z)."""
    half = 0.5 * np.asarray(angle, dtype=float)
    turn = np.zeros(half.shape + (4,))
    turn[..., 0], turn[..., 1 + axis] = np.cos(half), np.sin(half)
    return turn


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap angles (rad) into ``[-pi, pi)``."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def elementary_rotation(axis: int, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about coordinate axis 0 (x), 1 (y) or 2 (z).

    Parameters
    ----------
    axis : int
        0, 1 or 2.
    angle : array_like, shape (...)
        Angle in rad, right-handed.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    one, zero = np.ones_like(angle), np.zeros_like(angle)
    if axis == 0:
        rows = [[one, zero, zero], [zero, c, -s], [zero, s, c]]
    elif axis == 1:
        rows = [[c, zero, s], [zero, one, zero], [-s, zero, c]]
    elif axis == 2:
        rows = [[c, -s, zero], [s, c, zero], [zero, zero, one]]
    else:
        raise ValueError("axis must be 0, 1 or 2")
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def skew(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric cross-product matrices ``[v x]``, shape (..., 3, 3), from (..., 3)."""
    v = np.asarray(v, dtype=float)
    x, y, z = np.moveaxis(v, -1, 0)
    zero = np.zeros_like(x)
    return np.stack(
        [
            np.stack([zero, -z, y], axis=-1),
            np.stack([z, zero, -x], axis=-1),
            np.stack([-y, x, zero], axis=-1),
        ],
        axis=-2,
    )
