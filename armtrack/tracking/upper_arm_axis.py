"""The upper arm's long axis in its sensor's frame, from the shoulder's internal/external
rotation.

Neither the elbow's constraint nor gravity shows where the humerus points within the plane
the elbow flexes in (:mod:`armtrack.tracking.elbow_axes`: a relaxed arm hangs up to 8 deg
off the vertical), so a strap's tilt in that plane shifts elbow flexion by a constant.  The
accelerations show it where the upper arm swings about the shoulder, to a degree or so
(:mod:`armtrack.tracking.lever_arms`), not where the arm hangs (shrugs, the forearm rotation
test).  The shoulder's internal/external rotation test shows it better: with the upper arm
at the side and the elbow at 90 deg, the forearm is swung in and out by turning the humerus
about its own long axis, and the upper-arm sensor turns about that axis too.  Its skin
follows only part of the humerus's axial rotation (about 70 %: Cutti et al. 2005), but
about the same axis, so the direction of the sensor's angular velocity is the long axis
however much it lags.

A subject seldom turns the humerus about its axis alone: the elbow leaves the trunk as the
forearm swings out, a swing of the humerus about an axis fixed in the trunk, in step with
the rotation.  The rates' principal direction (the eigenvector of ``sum w w^T`` with the
largest eigenvalue) then tilts towards that axis, within the flexion plane for an
abduction: 2.5 deg for an abduction of 2 % of the rotation (0.7 deg per 35 deg), as much
as a strap's tilt.  Seen from the sensor, though, that swing's axis turns with the sensor
about the long axis, while the long axis stays put.  So the rates are fitted as

``w(t) = (w . u) [u + Rot(u, -phi(t)) b]``

with ``u`` the long axis, ``phi(t)`` the sensor's turn about it (the integral of ``w . u``)
and ``b``, perpendicular to ``u``, the swing's axis scaled by its rate per rate of turn:
the swing is taken out whatever its axis, size, or lag behind the rotation (realistic
profile, 10 subjects, ``reports/benchmarks.md``: 0.26 deg RMS left of the principal
direction's 2.50 with an abduction of 2 %, 0.24 of 2.00 with it lagging by 0.25 s, 0.87 of
6.21 with 5 %; 0.23 against 0.08 without any, the price of the two more parameters).  A
swing that does not follow the rotation's sign (an elbow that leaves the trunk both ways)
averages out of the principal direction, and the fit leaves it there too.

The gyro's bias in the static start is taken out first.  A fit is refused unless the
humerus turns far enough about one axis, and that axis lies within the strap convention's
reach of the sensor's x axis (the same plausibility as the elbow's fitted axes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from armtrack.core.rotations import quat_from_rotvec, quat_rotate
from armtrack.tracking.elbow_axes import (
    PLAUSIBLE_SPREADS,
    PRIOR_SPREAD,
    _tangent_basis,
    _turned,
)

#: rad, RMS excursion about the principal axis the humerus must turn by (an internal/
#: external rotation test of +-30 deg has about 0.35; a forearm rotation test, whose upper
#: arm only sways, under 0.05)
MIN_TURN = np.deg2rad(10.0)
#: the rates off the principal axis may carry at most this fraction of those along it (its
#: second eigenvalue against the first): the humerus turned about one axis
OFF_AXIS_MAX = 0.05
#: rad, how far from the principal direction the fit of the long axis also starts (a
#: swing of 5 % of the rotation tilts that direction by about 6 deg, and the fit started
#: there alone found a wrong minimum for 1 subject of 5)
START_SPREAD = np.deg2rad(5.0)
#: starts of the fit on a circle of :data:`START_SPREAD` about the principal direction
STARTS = 8


@dataclass(frozen=True)
class UpperArmAxis:
    """The upper arm's long axis found in a recording.

    Attributes
    ----------
    axis : ndarray (3,)
        Unit vector, upper-arm sensor frame, pointing distally (towards the elbow): the
        long axis with the swing that went with the rotation taken out.
    sd : float
        rad, its standard error in its least determined direction (the fit's).
    turn : float
        rad, RMS excursion of the sensor about the axis over the recording.
    off_axis : float
        Second eigenvalue of the rates' scatter against the first.
    from_sensor_x : float
        rad, angle between the axis and the sensor's x axis.
    principal_axis : ndarray (3,)
        Unit vector, sensor frame: the rates' principal direction, the swing still in it.
    swing : float
        rad/s per rad/s: the swing's rate per rate of the sensor's turn about the axis.
    """

    axis: np.ndarray
    sd: float
    turn: float
    off_axis: float
    from_sensor_x: float
    principal_axis: np.ndarray
    swing: float = 0.0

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


def humeral_rotation_axis(upper_arm_rate: np.ndarray, fs: float, start: int) -> UpperArmAxis:
    """The upper arm's long axis from its sensor's rates during humeral rotation.

    Parameters
    ----------
    upper_arm_rate : ndarray (N, 3)
        rad/s, upper-arm sensor frame (gaps NaN, skipped); the first ``start`` rows still.
    fs : float
        Hz.
    start : int
        Rows of the static start (their mean rate is the gyro's bias, taken out).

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
    x_axis = np.array([1.0, 0.0, 0.0])
    if len(moving) < 10:
        return UpperArmAxis(x_axis, float("inf"), 0.0, float("inf"), 0.0, x_axis)
    scatter = moving.T @ moving / len(moving)
    values, vectors = np.linalg.eigh(scatter)
    principal = _distal(vectors[:, -1])
    off_axis = float(values[1] / values[2]) if values[2] > 0.0 else float("inf")
    axis, swing, sd = _without_swing(moving, fs, principal)
    # the excursion about the axis: the rate along it integrated, its mean taken out
    along = np.cumsum(moving @ axis) / fs
    turn = float(np.sqrt(np.mean((along - along.mean()) ** 2)))
    return UpperArmAxis(axis, sd, turn, off_axis, float(np.arccos(np.clip(axis[0], -1.0, 1.0))),
                        principal, swing)


def _distal(axis: np.ndarray) -> np.ndarray:
    """``axis`` or its opposite, whichever points along the sensor's x (distally)."""
    return axis if axis[0] >= 0.0 else -axis


def _without_swing(rate: np.ndarray, fs: float, principal: np.ndarray
                   ) -> tuple[np.ndarray, float, float]:
    """The long axis with the swing that goes with the rotation taken out (the module's
    model, fitted by least squares from the principal direction and from
    :data:`STARTS` directions about it); returns the axis (3,), the swing's size and the
    axis's standard error (rad)."""
    basis = _tangent_basis(principal)

    def parts(x):
        axis = _turned(principal, basis, x[:2])
        swing = x[2:4] @ _tangent_basis(axis)
        along = rate @ axis
        turned = np.cumsum(along) / fs
        # the swing's axis as the sensor sees it: turned back about the long axis by the
        # sensor's own turn
        seen = quat_rotate(quat_from_rotvec(-(turned - turned.mean())[:, None] * axis), swing)
        fitted = along[:, None] * (axis + seen)
        return axis, swing, fitted

    def residuals(x):
        return (rate - parts(x)[2]).ravel()

    starts = [np.zeros(4)] + [
        np.r_[START_SPREAD * np.cos(angle), START_SPREAD * np.sin(angle), 0.0, 0.0]
        for angle in np.linspace(0.0, 2.0 * np.pi, STARTS, endpoint=False)]
    best = min((least_squares(residuals, x0) for x0 in starts), key=lambda fit: fit.cost)
    axis, swing, _ = parts(best.x)
    # the axis's covariance from the residuals' variance, their samples taken as
    # independent (what is left is mostly sensor noise and the skin's 5-8 Hz wobble); on
    # the realistic profile it says 0.5-0.6 deg where the axes found lie 0.1-0.4 deg off
    dof = max(1, best.fun.size - len(best.x))
    variance = 2.0 * best.cost / dof
    try:
        covariance = variance * np.linalg.inv(best.jac.T @ best.jac)[:2, :2]
        sd = float(np.sqrt(max(np.linalg.eigvalsh(covariance)[-1], 0.0)))
    except np.linalg.LinAlgError:
        sd = float("inf")
    return _distal(axis), float(np.linalg.norm(swing)), sd
