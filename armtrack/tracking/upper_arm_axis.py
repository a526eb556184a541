"""The upper arm's long axis in its sensor's frame, from the shoulder's internal/external
rotation.

Neither the elbow's constraint nor gravity shows where the humerus points within the plane
the elbow flexes in (:mod:`armtrack.tracking.elbow_axes`: a relaxed arm hangs up to 8 deg
off the vertical), so a strap's tilt in that plane shifts elbow flexion by a constant.  The
shoulder's internal/external rotation test shows it: with the upper arm at the side and the
elbow at 90 deg, the forearm is swung in and out by turning the humerus about its own long
axis, and the upper-arm sensor turns about that axis too.  Its skin follows only part of
the humerus's axial rotation (about 70 %: Cutti et al. 2005), but about the same axis, so
the direction of the sensor's angular velocity is the long axis however much it lags.

The axis is the principal direction of the rates (the eigenvector of ``sum w w^T`` with
the largest eigenvalue), after the gyro's bias in the static start is taken out.  Motion
about other axes (sway, the arm drifting forward) spreads the rates off that direction; a
fit is refused unless the humerus turns far enough about one axis, and that axis lies
within the strap convention's reach of the sensor's x axis (the same plausibility as the
elbow's fitted axes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armtrack.tracking.elbow_axes import CORRELATION_TIME, PLAUSIBLE_SPREADS, PRIOR_SPREAD

#: rad, RMS excursion about the principal axis the humerus must turn by (an internal/
#: external rotation test of +-30 deg has about 0.35; a forearm rotation test, whose upper
#: arm only sways, under 0.05)
MIN_TURN = np.deg2rad(10.0)
#: the rates off the principal axis may carry at most this fraction of those along it (its
#: second eigenvalue against the first): the humerus turned about one axis
OFF_AXIS_MAX = 0.05


@dataclass(frozen=True)
class UpperArmAxis:
    """The upper arm's long axis found in a recording.

    Attributes
    ----------
    axis : ndarray (3,)
        Unit vector, upper-arm sensor frame, pointing distally (towards the elbow).
    sd : float
        rad, its standard error (from the rates off the axis and the independent samples).
    turn : float
        rad, RMS excursion of the sensor about the axis over the recording.
    off_axis : float
        Second eigenvalue of the rates' scatter against the first.
    from_sensor_x : float
        rad, angle between the axis and the sensor's x axis.
    """

    axis: np.ndarray
    sd: float
    turn: float
    off_axis: float
    from_sensor_x: float

    def refusal(self) -> str | None:
        """Why the axis cannot be used (None: it can)."""
        if not self.turn >= MIN_TURN:
            return (f"the humerus hardly turns about its axis here ({np.rad2deg(self.turn):.0f}"
                    f" deg RMS, at least {np.rad2deg(MIN_TURN):.0f}: turn the forearm in and "
                    "out with the upper arm at the side, elbow at 90 deg)")
        if not self.off_axis <= OFF_AXIS_MAX:
            return (f"the upper arm turns about more than one axis here (off-axis share "
                    f"{self.off_axis:.2f}, at most {OFF_AXIS_MAX:.2f}: keep the upper arm at "
                    "the side while turning the forearm in and out)")
        limit = PLAUSIBLE_SPREADS * PRIOR_SPREAD
        if not self.from_sensor_x <= limit:
            return (f"the axis the upper arm turns about lies {np.rad2deg(self.from_sensor_x):.0f}"
                    f" deg from the sensor's x axis (a strap along the bone: at most "
                    f"{np.rad2deg(limit):.0f})")
        return None


def humeral_rotation_axis(upper_arm_rate: np.ndarray, fs: float, start: int, *,
                          correlation_time: float = CORRELATION_TIME) -> UpperArmAxis:
    """The upper arm's long axis from its sensor's rates during humeral rotation.

    Parameters
    ----------
    upper_arm_rate : ndarray (N, 3)
        rad/s, upper-arm sensor frame (gaps NaN, skipped); the first ``start`` rows still.
    fs : float
        Hz.
    start : int
        Rows of the static start (their mean rate is the gyro's bias, taken out).
    correlation_time : float
        s; the rates count as ``N / (fs correlation_time)`` independent samples.

    Returns
    -------
    UpperArmAxis
        Check :meth:`UpperArmAxis.refusal` before using it.
    """
    rate = np.asarray(upper_arm_rate, dtype=float)
    finite = np.all(np.isfinite(rate), axis=1)
    still = rate[:start][finite[:start]]
    bias = still.mean(axis=0) if len(still) else np.zeros(3)
    moving = rate[start:][finite[start:]] - bias
    if len(moving) < 2:
        return UpperArmAxis(np.array([1.0, 0.0, 0.0]), float("inf"), 0.0, float("inf"), 0.0)
    scatter = moving.T @ moving / len(moving)
    values, vectors = np.linalg.eigh(scatter)
    axis = vectors[:, -1] * (1.0 if vectors[0, -1] >= 0.0 else -1.0)
    off_axis = float(values[1] / values[2]) if values[2] > 0.0 else float("inf")
    # the excursion about the axis: the rate along it integrated, its mean taken out
    along = np.cumsum(moving @ axis) / fs
    turn = float(np.sqrt(np.mean((along - along.mean()) ** 2)))
    independent = max(1.0, len(moving) / (fs * correlation_time))
    sd = float(np.sqrt(max(values[1], 0.0) / max(values[2], 1e-300) / independent))
    return UpperArmAxis(axis, sd, turn, off_axis,
                        float(np.arccos(np.clip(axis[0], -1.0, 1.0))))
