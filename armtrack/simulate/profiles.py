"""Smooth time profiles for simulated joint motion.

Motion is built on an internal grid of at least 1 kHz and fitted by an interpolating quintic
spline; that spline *is* the true trajectory, so its value and first two derivatives at any
instant are exact for the simulation.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import make_interp_spline

INTERNAL_RATE = 1000.0  # Hz


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend ``10 s^3 - 15 s^4 + 6 s^5`` of ``s`` clipped to [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


def keyframes(t: np.ndarray, times: list[float], values: list[float]) -> np.ndarray:
    """Piecewise minimum-jerk path through ``(times[i], values[i])``, at rest at each key.

    Before the first key and after the last the value is held.
    """
    out = np.full_like(t, values[0], dtype=float)
    for (t0, v0), (t1, v1) in zip(zip(times, values, strict=True),
                                  zip(times[1:], values[1:], strict=True), strict=False):
        inside = t >= t0
        out[inside] = v0 + (v1 - v0) * minimum_jerk((t[inside] - t0) / (t1 - t0))
    return out


def smooth_window(t: np.ndarray, start: float, stop: float, ramp: float) -> np.ndarray:
    """0 outside ``[start, stop]``, 1 inside, with minimum-jerk ramps of ``ramp`` s."""
    return minimum_jerk((t - start) / ramp) * minimum_jerk((stop - t) / ramp)


class Trajectory:
    """Vector-valued smooth trajectory with exact derivatives, from samples on a fine grid.

    Parameters
    ----------
    t : ndarray, shape (M,)
        Strictly increasing grid times, s (spacing <= 1 ms).
    values : ndarray, shape (M, D)
        Samples of D channels.

    Notes
    -----
    Outside ``[t[0], t[-1]]`` the trajectory is held at its end values with zero
    derivatives; the simulator keeps the arm still at both ends so this is exact.
    """

    def __init__(self, t: np.ndarray, values: np.ndarray):
        self.t, self.values = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
        self.t0, self.t1 = float(t[0]), float(t[-1])
        self._spline = make_interp_spline(t, values, k=5)
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)

    def __call__(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        """Value (derivative 0), rate (1) or acceleration (2) at times ``t``, shape (N, D)."""
        t = np.asarray(t, dtype=float)
        clipped = np.clip(t, self.t0, self.t1)
        spline = (self._spline, self._d1, self._d2)[derivative]
        out = spline(clipped)
        if derivative:
            out[(t < self.t0) | (t > self.t1)] = 0.0
        return out
