"""Arm kinematics from segment orientations: joint positions and joint angles.

Segment frames (the package conventions): x along the segment pointing distally; in the
start pose (arm
hanging, forearm neutral) y anterior and z lateral.  A sensor's frame is its segment's frame
rolled about x: ``world_from_sensor = world_from_segment Rx(roll)``.  All functions work on
whole arrays (N samples) at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armtrack.core.rotations import (
    quat_axis,
    quat_conjugate,
    quat_from_rotvec,
    quat_matrix,
    quat_multiply,
    quat_rotate,
    twist_angle,
    wrap_angle,
)

X_AXIS = np.array([1.0, 0.0, 0.0])
#: humerus frame of ISB (X anterior, Y proximal along the humerus, Z lateral) in segment axes
SEGMENT_FROM_ISB_HUMERUS = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def roll_quaternion(roll: float) -> np.ndarray:
    """Quaternion (4,) of ``Rx(roll)``."""
    return quat_from_rotvec(np.array([roll, 0.0, 0.0]))


def segment_orientation(sensor_quat: np.ndarray, roll: float) -> np.ndarray:
    """``world_from_segment`` (N, 4) from ``world_from_sensor`` (N, 4) and the roll (rad)."""
    return quat_multiply(sensor_quat, roll_quaternion(-roll))


def segment_axis(segment_quat: np.ndarray) -> np.ndarray:
    """Segment long axis (distal direction) in the world, unit vectors (N, 3)."""
    return quat_axis(segment_quat, 0)


def joint_positions(upper_arm_quat: np.ndarray, forearm_quat: np.ndarray,
                    upper_arm_length: float, forearm_length: float,
                    shoulder: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Elbow and wrist positions (the paper's eqs. 4-5 with the right lengths).

    Parameters
    ----------
    upper_arm_quat, forearm_quat : ndarray (N, 4)
        Sensor-to-world or segment-to-world quaternions (only the x axis is used).
    upper_arm_length, forearm_length : float
        Shoulder-elbow and elbow-wrist, m.
    shoulder : ndarray (N, 3), optional
        Shoulder displacement from its start, m; zero (fixed shoulder) by default.

    Returns
    -------
    elbow, wrist : ndarray (N, 3)
        m, world axes, origin at the start position of the shoulder.
    """
    elbow = upper_arm_length * segment_axis(upper_arm_quat)
    if shoulder is not None:
        elbow = elbow + shoulder
    wrist = elbow + forearm_length * segment_axis(forearm_quat)
    return elbow, wrist


def elbow_flexion(upper_arm_quat: np.ndarray, forearm_quat: np.ndarray) -> np.ndarray:
    """Angle between the segment long axes, rad (N,); 0 with the arm straight."""
    cos = np.sum(segment_axis(upper_arm_quat) * segment_axis(forearm_quat), axis=1)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def elbow_constraint_misfit(upper_arm_segment: np.ndarray,
                            forearm_segment: np.ndarray) -> np.ndarray:
    """How far the forearm leaves the plane its elbow flexes in, rad (N,).

    The elbow flexes about the upper arm's z axis and pronates about the forearm's x axis,
    so with exact segment frames the forearm's long axis stays perpendicular to the
    flexion axis whatever the arm does (Laidig et al. 2017); this is the angle between the
    forearm's axis and that plane, signed towards the upper arm's +z.  Orientation errors
    and skin moving over the bone show in it where the elbow is bent; with the elbow
    straight the forearm's axis is the upper arm's, and the forearm's commonest error, a
    turn about the vertical while the arm hangs, leaves it in the plane.  A real elbow is
    no exact pair of perpendicular hinges, so on a real arm it is not 0 even with exact
    frames (``reports/benchmarks.md``, "The elbow's constraint as a check of a recording").

    Parameters
    ----------
    upper_arm_segment, forearm_segment : ndarray (N, 4)
        ``world_from_segment`` quaternions.
    """
    across = np.sum(quat_axis(upper_arm_segment, 2) * segment_axis(forearm_segment), axis=1)
    return np.arcsin(np.clip(across, -1.0, 1.0))


def forearm_rotation(upper_arm_segment: np.ndarray, forearm_segment: np.ndarray) -> np.ndarray:
    """Pronation/supination, rad (N,): twist about the forearm axis relative to the upper arm.

    The twist about x of ``upper_arm^-1 * forearm`` (segment quaternions); with the elbow a
    hinge about the upper arm's z axis this is exactly the forearm's own axial rotation,
    0 in the start pose.
    """
    relative = quat_multiply(quat_conjugate(upper_arm_segment), forearm_segment)
    return twist_angle(relative, X_AXIS)


def thorax_frame(upper_arm_segment_start: np.ndarray) -> np.ndarray:
    """ISB thorax frame (3, 3) in world axes (X anterior, Y up, Z lateral right).

    The trunk is taken as fixed in the world and upright; its anterior direction is the
    upper arm's y axis in the start pose (mean of the given (M, 4) quaternions).
    """
    anterior = quat_rotate(np.atleast_2d(upper_arm_segment_start), np.array([0.0, 1.0, 0.0]))
    anterior = anterior.mean(axis=0)
    anterior[2] = 0.0
    anterior /= np.linalg.norm(anterior)
    up = np.array([0.0, 0.0, 1.0])
    return np.column_stack([anterior, up, np.cross(anterior, up)])


def euler_yxy(matrix: np.ndarray) -> np.ndarray:
    """Intrinsic Y-X-Y Euler angles (rad, (N, 3)) of rotation matrices (N, 3, 3).

    ``R = Ry(a) Rx(b) Ry(c)`` with ``b`` in [0, pi] (scipy's ``as_euler("YXY")`` convention);
    at ``b`` = 0 or pi only ``a + c`` (or ``a - c``) is defined and ``c`` is set to 0.
    """
    beta = np.arccos(np.clip(matrix[:, 1, 1], -1.0, 1.0))
    alpha = np.arctan2(matrix[:, 0, 1], matrix[:, 2, 1])
    gamma = np.arctan2(matrix[:, 1, 0], -matrix[:, 1, 2])
    locked = np.sin(beta) < 1e-6
    if locked.any():  # R = Ry(a +- c): put it all in a
        m = matrix[locked]
        up = m[:, 1, 1] > 0  # b = 0: R = Ry(a); b = pi: R = Ry(a) diag(1, -1, -1)
        sign = np.where(up, 1.0, -1.0)
        alpha[locked] = np.arctan2(sign * m[:, 0, 2], sign * m[:, 2, 2])
        gamma[locked] = 0.0
        beta[locked] = np.where(up, 0.0, np.pi)
    return np.column_stack([alpha, beta, gamma])


def isb_shoulder_angles(upper_arm_segment: np.ndarray, thorax: np.ndarray) -> np.ndarray:
    """ISB humerus angles against the thorax (Wu et al. 2005, Y-X-Y), rad (N, 3).

    Columns: plane of elevation, elevation (positive with the arm raised; ISB's second
    angle is its negative), axial rotation.  Near zero elevation the first and third angles
    are not separable (gimbal lock); their sum is still meaningful.
    """
    out = np.full((len(upper_arm_segment), 3), np.nan)
    ok = np.all(np.isfinite(upper_arm_segment), axis=1)
    if not ok.any():
        return out
    q = upper_arm_segment[ok]
    segment = quat_matrix(q)
    # thorax^T @ segment @ M for every sample as one (N, 9) x (9, 9) product:
    # kron(T, M)[3k + l, 3i + j] = T[k, i] M[l, j]
    relative = (segment.reshape(-1, 9) @ np.kron(thorax, SEGMENT_FROM_ISB_HUMERUS)).reshape(
        -1, 3, 3)
    alpha, beta, gamma = euler_yxy(relative).T
    # scipy keeps the middle angle in [0, pi]; ISB's is -elevation: Ry(a+pi)Rx(b)Ry(c+pi)
    out[ok] = np.column_stack([wrap_angle(alpha - np.pi), beta, wrap_angle(gamma - np.pi)])
    return out


@dataclass
class JointAngles:
    """The arm's joint angles over N samples, rad; NaN where the orientations are missing.

    Attributes
    ----------
    elbow_flexion : ndarray (N,)
        :func:`elbow_flexion`.
    forearm_rotation : ndarray (N,)
        :func:`forearm_rotation`.
    shoulder : ndarray (N, 3)
        :func:`isb_shoulder_angles`: plane of elevation, elevation, axial rotation.
    """

    elbow_flexion: np.ndarray
    forearm_rotation: np.ndarray
    shoulder: np.ndarray

    @classmethod
    def of(cls, upper_arm_segment: np.ndarray, forearm_segment: np.ndarray,
           thorax: np.ndarray) -> JointAngles:
        """The angles of ``world_from_segment`` quaternions (N, 4) of both segments, the
        shoulder's against the ISB ``thorax`` frame (3, 3) in world axes
        (:func:`thorax_frame`)."""
        return cls(elbow_flexion(upper_arm_segment, forearm_segment),
                   forearm_rotation(upper_arm_segment, forearm_segment),
                   isb_shoulder_angles(upper_arm_segment, thorax))

    @classmethod
    def missing(cls, n: int) -> JointAngles:
        """N samples of NaN, to be filled stretch by stretch (:meth:`put`)."""
        return cls(np.full(n, np.nan), np.full(n, np.nan), np.full((n, 3), np.nan))

    def put(self, rows: slice, part: JointAngles) -> None:
        """Set ``rows`` to ``part``'s angles (as many samples as ``rows`` holds)."""
        self.elbow_flexion[rows] = part.elbow_flexion
        self.forearm_rotation[rows] = part.forearm_rotation
        self.shoulder[rows] = part.shoulder
