"""A sensor strapped to the skin: it lags the bone's axial rotation, wobbles on the soft
tissue, and measures a field that varies in space.

Computed on a 1 kHz grid spanning the session and read at the sample times (interpolated)
or averaged over each sample period; the grid's second difference of the sensor's path is
its kinematic acceleration (the path is a quintic spline of the pose, so the difference is
exact to well under a micro-g at this step).
"""

from __future__ import annotations

import numpy as np

from armtrack.core.rotations import elementary_rotation

from .arm import ArmGeometry, arm_state
from .profiles import Trajectory
from .realism import SKIN_AXIAL_FOLLOW, WOBBLE_HZ, Realism, random_gradient, wobble
from .sensors import ideal_imu

GRID_RATE = 1000.0  # Hz
#: pose channel of the rotation the skin lags: humeral axial rotation, forearm pronation
LAGGED_CHANNEL = {"upper_arm": 2, "forearm": 4}


class SkinSensor:
    """Ideal signals of one sensor on the skin of its segment.

    Parameters
    ----------
    geometry : ArmGeometry
    trajectory : Trajectory
        The pose (:data:`~armtrack.simulate.arm.POSE_CHANNELS`).
    name : {"upper_arm", "forearm"}
    field_world : ndarray (3,)
        Earth field at the start shoulder, ENU, uT.
    realism : Realism
        ``soft_tissue`` (skin lag and wobble) and ``field_gradient`` are applied.
    rng : numpy.random.Generator
        Draws the wobble frequency.
    gradient : ndarray (3, 3), optional
        The room's field gradient, uT/m (:func:`~armtrack.simulate.realism.random_gradient`):
        one field for every sensor of a session, as in a real room; drawn from ``rng`` for
        this sensor alone when not given.
    """

    def __init__(self, geometry: ArmGeometry, trajectory: Trajectory, name: str,
                 field_world: np.ndarray, realism: Realism, rng: np.random.Generator,
                 gradient: np.ndarray | None = None):
        self.geometry, self.trajectory, self.name = geometry, trajectory, name
        self.follow = SKIN_AXIAL_FOLLOW[name] if realism.soft_tissue else 1.0
        self.grid = np.arange(-0.2, trajectory.t1 + 0.2, 1.0 / GRID_RATE)
        rotation, omega, position = self._kinematics(self.grid)
        dt = 1.0 / GRID_RATE
        accel = np.empty_like(position)
        accel[1:-1] = (position[2:] - 2.0 * position[1:-1] + position[:-2]) / dt**2
        accel[0], accel[-1] = accel[1], accel[-2]
        if realism.soft_tissue:
            accel = accel + wobble(accel, GRID_RATE, rng.uniform(*WOBBLE_HZ))
        field = np.asarray(field_world, dtype=float)
        if realism.field_gradient:
            gradient = random_gradient(rng) if gradient is None else np.asarray(gradient)
            field = field + position @ gradient.T
        self._values = np.hstack(ideal_imu(rotation, omega, accel, field))  # (M, 9)
        self._cumulative = np.vstack([np.zeros((1, 9)), np.cumsum(self._values, axis=0)])

    def _kinematics(self, times: np.ndarray):
        """world_from_sensor (N, 3, 3), angular velocity (N, 3) rad/s and position (N, 3) m
        of the sensor at ``times``."""
        state = arm_state(self.geometry, self.trajectory, times)
        segment = getattr(state, self.name)
        mount = getattr(self.geometry, f"{self.name}_sensor")
        channel = LAGGED_CHANNEL[self.name]
        start = self.trajectory(np.array([0.0]))[0, channel]
        lag = (1.0 - self.follow) * (state.pose[:, channel] - start)
        lag_rate = (1.0 - self.follow) * self.trajectory(times, 1)[:, channel]
        skin = segment.rotation @ elementary_rotation(0, -lag)
        omega = segment.angular_velocity - lag_rate[:, None] * segment.rotation[:, :, 0]
        if self.name == "upper_arm":
            joint, length = state.shoulder, self.geometry.upper_arm_length
        else:
            joint, length = state.elbow, self.geometry.forearm_length
        position = joint + np.einsum("nij,j->ni", skin, mount.offset(length))
        return skin @ mount.segment_from_sensor(), omega, position

    def rotation(self, times: np.ndarray) -> np.ndarray:
        """world_from_sensor (N, 3, 3) at ``times`` (the truth's sensor orientation)."""
        return self._kinematics(np.asarray(times, dtype=float))[0]

    def ideal(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(acc, gyr, mag), each (N, 3), at ``times`` (s)."""
        values = np.column_stack([np.interp(times, self.grid, self._values[:, k])
                                  for k in range(9)])
        return values[:, 0:3], values[:, 3:6], values[:, 6:9]

    def period_means(self, times: np.ndarray, fs: float):
        """(acc, gyr, mag), each (N, 3): means over the sample periods ending at ``times``."""
        hi = np.searchsorted(self.grid, times, side="right")
        lo = np.searchsorted(self.grid, np.asarray(times) - 1.0 / fs, side="right")
        values = (self._cumulative[hi] - self._cumulative[lo]) / np.maximum(hi - lo, 1)[:, None]
        return values[:, 0:3], values[:, 3:6], values[:, 6:9]
