"""Exact rigid-body kinematics of a chain of elementary rotations, vectorised over time.

A chain is a product ``R = C_0 A_1(q_1) C_1 A_2(q_2) ...`` of constant matrices ``C`` and
rotations ``A_i`` about a local coordinate axis by a joint angle ``q_i(t)``.  With the joint
angles and their first two time derivatives known, the world angular velocity and
acceleration follow in closed form:

``omega = sum_i P_i a_i qdot_i`` and
``alpha = sum_i (omega_<i x P_i a_i) qdot_i + P_i a_i qddot_i``,

where ``P_i`` is the product of everything before joint ``i`` and ``omega_<i`` the angular
velocity of that prefix.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armtrack.core.rotations import elementary_rotation


@dataclass
class Joint:
    """One elementary rotation of a chain.

    Attributes
    ----------
    axis : int
        Local axis, 0 (x), 1 (y) or 2 (z).
    angle, rate, acceleration : ndarray, shape (N,)
        Joint angle (rad) and its first and second time derivatives (rad/s, rad/s^2).
    """

    axis: int
    angle: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray

    def scaled(self, sign: float) -> Joint:
        """The same joint with angle and derivatives multiplied by ``sign``."""
        return Joint(self.axis, sign * self.angle, sign * self.rate, sign * self.acceleration)


@dataclass
class ChainState:
    """Orientation and its derivatives at N instants.

    Attributes
    ----------
    rotation : ndarray, shape (N, 3, 3)
        ``world_from_frame`` rotation matrices.
    angular_velocity : ndarray, shape (N, 3)
        World-frame angular velocity, rad/s.
    angular_acceleration : ndarray, shape (N, 3)
        World-frame angular acceleration, rad/s^2.
    """

    rotation: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray


def chain_state(n: int, elements: list, start: ChainState | None = None) -> ChainState:
    """Evaluate a chain of constant matrices and :class:`Joint` rotations.

    Parameters
    ----------
    n : int
        Number of instants.
    elements : list of ndarray (3, 3) or Joint
        Applied left to right (each one in the frame produced by those before it).
    start : ChainState, optional
        State to begin from (e.g. the parent segment); identity at rest by default.

    Returns
    -------
    ChainState
    """
    if start is None:
        rotation = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        omega = np.zeros((n, 3))
        alpha = np.zeros((n, 3))
    else:
        rotation = start.rotation.copy()
        omega = start.angular_velocity.copy()
        alpha = start.angular_acceleration.copy()
    for element in elements:
        if isinstance(element, Joint):
            axis_world = rotation[:, :, element.axis]
            rate = element.rate[:, None]
            alpha = (alpha + np.cross(omega, axis_world) * rate
                     + axis_world * element.acceleration[:, None])
            omega = omega + axis_world * rate
            rotation = rotation @ elementary_rotation(element.axis, element.angle)
        else:
            rotation = rotation @ np.asarray(element, dtype=float)
    return ChainState(rotation, omega, alpha)


def point_acceleration(state: ChainState, offset_world: np.ndarray) -> np.ndarray:
    """Acceleration of a point fixed on a rotating body relative to its origin, m/s^2.

    ``alpha x r + omega x (omega x r)`` with ``r`` (N, 3) the world-frame offset from the
    body's origin.
    """
    w = state.angular_velocity
    return np.cross(state.angular_acceleration, offset_world) + np.cross(
        w, np.cross(w, offset_world))
