"""Where the upper arm points in its sensor's frame, from the sensors' accelerations.

The elbow's constraint leaves the upper arm's long axis within the flexion plane unseen
(:mod:`armtrack.tracking.elbow_axes`), and a strap's tilt in that plane shifts elbow flexion
by a constant.  The accelerations show it wherever the upper arm swings about the shoulder
(reaching, drawing): a point of a rigid body at ``p`` from its sensor accelerates by
``K p`` more than the sensor, with ``K = [alpha x] + [omega x]^2`` (Seel et al. 2012, joint
position estimation).  So, in the world frame,

- about a shoulder that holds still, the upper-arm sensor's free acceleration is
  ``K_u R_u r_u``, with ``r_u`` the sensor from the shoulder in the sensor's frame;
- at the elbow, both sensors give the same acceleration:
  ``a_u + K_u R_u o_u = a_f - K_f R_f e_f``, with ``o_u`` the elbow from the upper-arm
  sensor and ``e_f`` the forearm sensor from the elbow.

``r_u + o_u`` is then the shoulder-to-elbow line, the humerus's long axis, in the upper-arm
sensor's frame, whatever the sensor's place on the skin (the skin's offset cancels).  A
shoulder that moves along the upper arm (the scapula's protraction with each reach, a shrug
with the arm hanging) lengthens that line but hardly turns it.

Fitted by linear least squares in a band of :data:`LEVER_BAND` (the static start's gravity
removed), with two further terms per sensor: an accelerometer's scale and misalignment
residue (0.5 % of gravity, as much as the rotation terms' own error; the simulator's
``acc_calibration``) and an orientation's constant tilt error both add ``R S R^T g`` with a
constant ``S`` (3, 3), fitted with the levers.  The elbow relation fixes each elbow lever
only up to a shift along the flexion axis (every point of a hinge's axis keeps it), so the
elbow levers carry a prior about a nominal mounting (:data:`ELBOW_LEVER_SPREAD`).

The in-plane turn the fit finds is used only where the fit determines it
(:data:`MAX_TURN_SD`) and within a strap's reach of the sensor's x axis
(:data:`MAX_TURN`), and is shrunk towards the sensor's x axis by its standard error (a soft
threshold, :data:`SHRINK`): a strap on its bone is kept as it is where the accelerations
cannot tell it from a small tilt.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from armtrack.core.rotations import quat_matrix, skew
from armtrack.tracking import elbow_axes, shoulder

#: Hz, the band the levers are fitted in (the movement's, above the orientation's slow
#: errors and below the skin's wobble)
LEVER_BAND = (0.1, 6.0)
#: s, over which the fit's residuals are correlated (the band's upper edge smooths the
#: noise over ``1 / (2 f)``): the samples count as ``duration / this`` independent ones in
#: the standard errors
CORRELATION_TIME = 1.0 / (2.0 * LEVER_BAND[1])
#: m, S.D. of each elbow lever about its nominal mounting, in every direction (what fixes
#: the direction along the flexion axis that the elbow relation leaves free)
ELBOW_LEVER_SPREAD = 0.02
#: S.D. of each entry of an accelerometer's residue ``S`` (a fraction of gravity: 0.02 is
#: a 1-degree tilt, four times the data sheets' calibration residue), so that a motion that
#: shows some of them only does not leave the fit singular
RESIDUE_SPREAD = 0.02
#: m, the nominal elbow levers in their sensors' frames: the elbow 2 cm beyond the upper-arm
#: sensor and 4 cm under it (against its z axis, the skin normal); the forearm sensor 21 cm
#: from the elbow (a 25-cm forearm, the sensor 4 cm before the wrist), 3 cm off its bone
NOMINAL_ELBOW_LEVERS = {"upper_arm": (0.02, 0.0, -0.04), "forearm": (0.21, 0.0, 0.03)}
#: rad, largest in-plane turn taken: a strap within 5 deg of its bone, with the fit's error
MAX_TURN = np.deg2rad(8.0)
#: rad, the fit's standard error of the turn must be within this (the upper arm swung
#: about the shoulder: reaching, drawing; a forearm rotation test or shrugs with the arm
#: hanging give 5-10 deg)
MAX_TURN_SD = np.deg2rad(1.5)
#: rad, least standard error credited to the turn (the model's own errors: a shoulder
#: that moves, soft tissue; the fit's formal error on circles is 0.4 deg, its error 1.6)
TURN_SD_FLOOR = np.deg2rad(1.0)
#: the shoulder-to-elbow line found may differ from the given length by this fraction at
#: most: a shoulder that moves with the arm lengthens it (the scapula's protraction with
#: each reach: about 9 %, realistic profile), one that moves with the trunk more (IMUs from
#: the real wheelchair-racing markers: 0.42 m against 0.22), and turns it too (4-12 deg)
LENGTH_MISMATCH = 0.25
#: the turn is shrunk towards 0 by this many of its standard errors (soft threshold): with
#: straps on their bones (the idealised simulator) reaching at 25 Hz finds turns of up to
#: 2 deg, which 2 keep at 0 (1.5 left 0.5 deg of them and made flexion 0.34 deg instead of
#: 0.28; realistic reaching 2.2 instead of 2.4 deg)
SHRINK = 2.0


@dataclass
class SensorLevers:
    """The sensors' places found from their accelerations.

    Attributes
    ----------
    shoulder_to_sensor : ndarray (3,)
        m, the upper-arm sensor from the shoulder, upper-arm sensor frame.
    sensor_to_elbow : ndarray (3,)
        m, the elbow from the upper-arm sensor, upper-arm sensor frame.
    elbow_to_forearm_sensor : ndarray (3,)
        m, the forearm sensor from the elbow, forearm sensor frame.
    shoulder_to_elbow_covariance : ndarray (3, 3)
        m^2, the covariance of :attr:`shoulder_to_elbow`.
    samples : int
        Samples fitted.
    elbow_to_forearm_sensor_covariance : ndarray (3, 3) or None
        m^2, the covariance of :attr:`elbow_to_forearm_sensor` (its prior included).
    """

    shoulder_to_sensor: np.ndarray
    sensor_to_elbow: np.ndarray
    elbow_to_forearm_sensor: np.ndarray
    shoulder_to_elbow_covariance: np.ndarray
    samples: int
    elbow_to_forearm_sensor_covariance: np.ndarray | None = None

    @property
    def shoulder_to_elbow(self) -> np.ndarray:
        """m (3,), the humerus's long axis times its length, upper-arm sensor frame."""
        return self.shoulder_to_sensor + self.sensor_to_elbow


@dataclass
class SensorSignals:
    """Both sensors' specific forces (m/s^2) and rates (rad/s), (N, 3) each in their own
    frames, that the levers are fitted to, and the upper arm's length as given (m; what the
    shoulder-to-elbow line found is checked against, :func:`in_plane_axis`)."""

    upper_arm_acc: np.ndarray
    forearm_acc: np.ndarray
    upper_arm_gyr: np.ndarray
    forearm_gyr: np.ndarray
    upper_arm_length: float | None = None

    def levers(self, upper_arm_sensor: np.ndarray, forearm_sensor: np.ndarray, start: int,
               fs: float) -> SensorLevers | None:
        """:func:`fit_sensor_levers` of these signals with the given ``world_from_sensor``
        quaternions (N, 4) of the same rows."""
        return fit_sensor_levers(upper_arm_sensor, forearm_sensor, self.upper_arm_acc,
                                 self.forearm_acc, self.upper_arm_gyr, self.forearm_gyr, fs,
                                 start)


@dataclass
class InPlaneAxis:
    """The upper arm's long axis within the flexion plane, as the levers give it.

    Attributes
    ----------
    turn : float
        rad, the levers' shoulder-to-elbow line from the sensor's x axis about the flexion
        axis made perpendicular to that x axis (:func:`in_plane_turn`); NaN without a fit.
    turn_sd : float
        rad, its standard error.
    used : float
        rad, the turn applied: 0 where refused, else ``turn`` shrunk by :data:`SHRINK`
        standard errors (at least :data:`TURN_SD_FLOOR`).
    axis : ndarray (3,)
        Unit vector, upper-arm sensor frame: the long axis used (perpendicular to the
        flexion axis).
    refused : str
        Why the turn was not used, in one line (empty where it was).
    """

    turn: float
    turn_sd: float
    used: float
    axis: np.ndarray
    refused: str = ""


def _band(x: np.ndarray, fs: float) -> np.ndarray:
    """``x`` (N, ...) band-passed in :data:`LEVER_BAND` along time."""
    return shoulder.band_pass(x.reshape(len(x), -1), fs, LEVER_BAND).reshape(x.shape)


def _derivative(x: np.ndarray, fs: float) -> np.ndarray:
    """d/dt of (N, D) rows sampled at ``fs`` Hz by the five-point central difference (the
    three-point one loses 4 % of a 2-Hz movement's angular acceleration at 25 Hz, and the
    fit turns the levers to make up for it: 2 deg on some subjects), the ends by
    ``numpy.gradient``.  The input is smoothed within the band first: a difference of the
    raw rates would carry their noise times ``fs`` into the design, which biases a
    least-squares fit."""
    out = np.gradient(x, 1.0 / fs, axis=0)
    if len(x) >= 5:
        out[2:-2] = (x[:-4] - 8.0 * x[1:-3] + 8.0 * x[3:-1] - x[4:]) * (fs / 12.0)
    return out


def _sensor_terms(sensor: np.ndarray, acc: np.ndarray, gyr: np.ndarray, fs: float,
                  start: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One sensor's band-passed free acceleration (N, 3), lever design ``K R`` (N, 3, 3) and
    calibration design (N, 3, 9) of ``R S R^T g``, world frame."""
    rotation = quat_matrix(sensor)
    gravity = shoulder.start_gravity(sensor, acc, start)
    free = shoulder.free_acceleration(sensor, acc, start, gravity)
    omega, _ = shoulder.world_rates(sensor, gyr, start, fs)
    alpha = _derivative(gaussian_filter1d(omega, fs / (4.0 * np.pi * LEVER_BAND[1]), axis=0),
                        fs)
    lever = (skew(alpha) + skew(omega) @ skew(omega)) @ rotation
    gravity_in_sensor = np.einsum("nji,j->ni", rotation, gravity)
    residue = np.einsum("nik,nj->nikj", rotation, gravity_in_sensor).reshape(-1, 3, 9)
    return _band(free, fs), _band(lever, fs), _band(residue, fs)


def fit_sensor_levers(upper_arm_sensor: np.ndarray, forearm_sensor: np.ndarray,
                      upper_arm_acc: np.ndarray, forearm_acc: np.ndarray,
                      upper_arm_gyr: np.ndarray, forearm_gyr: np.ndarray, fs: float,
                      start: int) -> SensorLevers | None:
    """Both sensors' levers from their accelerations (module docstring).

    Parameters
    ----------
    upper_arm_sensor, forearm_sensor : ndarray (N, 4)
        ``world_from_sensor`` quaternions on a shared heading (gap-free).
    upper_arm_acc, forearm_acc : ndarray (N, 3)
        m/s^2, specific force, sensor frames.
    upper_arm_gyr, forearm_gyr : ndarray (N, 3)
        rad/s, sensor frames.
    fs : float
        Hz.
    start : int
        Samples of the static start (its gravity and gyro bias are removed).

    Returns
    -------
    SensorLevers or None
        None where there are too few rows or anything is not finite.
    """
    arrays = (upper_arm_sensor, forearm_sensor, upper_arm_acc, forearm_acc, upper_arm_gyr,
              forearm_gyr)
    n = len(upper_arm_sensor)
    if n < max(10, 2 * start) or not all(np.all(np.isfinite(a)) for a in arrays):
        return None
    free_u, lever_u, residue_u = _sensor_terms(upper_arm_sensor, upper_arm_acc,
                                               upper_arm_gyr, fs, start)
    free_f, lever_f, residue_f = _sensor_terms(forearm_sensor, forearm_acc, forearm_gyr, fs,
                                               start)
    # unknowns (27): r_u, o_u, e_f (3 each), S_u, S_f (9 each)
    zero3, zero9 = np.zeros_like(lever_u), np.zeros_like(residue_u)
    shoulder_rows = np.concatenate([lever_u, zero3, zero3, residue_u, zero9], axis=2)
    elbow_rows = np.concatenate([lever_u, lever_u, lever_f, zero9, residue_f], axis=2)
    design = np.concatenate([shoulder_rows, elbow_rows]).reshape(-1, 27)
    target = np.concatenate([free_u, free_f]).reshape(-1)
    # the normal equations (27 x 27): the rows are many, the unknowns few
    gram, moment = design.T @ design, design.T @ target
    residual = target - design @ np.linalg.lstsq(gram, moment, rcond=None)[0]
    noise = float(np.sqrt(residual @ residual / max(1, len(target) - 27)))
    if not noise > 0:
        return None
    # weight the rows as independent samples, then add the priors
    independent = max(1.0, n / (fs * CORRELATION_TIME))
    weight = independent / n / noise**2
    nominal = np.zeros(27)
    nominal[3:6], nominal[6:9] = (NOMINAL_ELBOW_LEVERS[k] for k in ("upper_arm", "forearm"))
    spreads = np.concatenate([np.full(6, ELBOW_LEVER_SPREAD), np.full(18, RESIDUE_SPREAD)])
    precision = np.zeros(27)
    precision[3:] = 1.0 / spreads**2
    system = weight * gram + np.diag(precision)
    try:
        covariance = np.linalg.inv(system)
    except np.linalg.LinAlgError:
        return None
    found = np.linalg.solve(system, weight * moment + precision * nominal)
    pick = np.zeros((3, 27))
    pick[:, 0:3] = pick[:, 3:6] = np.eye(3)
    return SensorLevers(found[0:3], found[3:6], found[6:9], pick @ covariance @ pick.T, n,
                        covariance[6:9, 6:9])


def in_plane_axis(levers: SensorLevers | None, flexion_axis: np.ndarray,
                  upper_arm_length: float | None = None) -> InPlaneAxis:
    """The upper arm's long axis within the flexion plane (module docstring).

    Parameters
    ----------
    levers : SensorLevers or None
        From :func:`fit_sensor_levers` (None: the sensor's x axis, refused).
    flexion_axis : ndarray (3,)
        Unit vector, upper-arm sensor frame.
    upper_arm_length : float, optional
        m, the length given (a tape's): a shoulder-to-elbow line whose length is off it by
        more than :data:`LENGTH_MISMATCH` is refused (the shoulder moved with the trunk).

    Returns
    -------
    InPlaneAxis
        ``axis`` the sensor's x axis turned by ``used`` about ``flexion_axis`` made
        perpendicular to it (:func:`in_plane_turn`).
    """
    x_axis = np.array([1.0, 0.0, 0.0])
    # without a fit, the sensor's x axis itself (turn 0): the frame the axis is given in
    line = x_axis if levers is None else levers.shoulder_to_elbow
    found = in_plane_turn(line, np.zeros((3, 3)) if levers is None
                          else levers.shoulder_to_elbow_covariance, flexion_axis)
    turn, sd = found.turn, found.sd

    def result(turn, sd, used, refused=""):
        return InPlaneAxis(float(turn), float(sd), float(used), found.turned(used), refused)

    if levers is None:
        return result(np.nan, np.nan, 0.0, "no lever fit (gaps or too few rows)")
    if not found.along_length > 0:
        return result(turn, sd, 0.0, "the shoulder-to-elbow line found points away from "
                      "the sensor's x axis")
    length = float(np.linalg.norm(line))
    if upper_arm_length and not abs(length / upper_arm_length - 1.0) <= LENGTH_MISMATCH:
        return result(turn, sd, 0.0, f"the shoulder-to-elbow line found is {length:.2f} m "
                      f"long against the {upper_arm_length:.2f} m given (at most "
                      f"{100 * LENGTH_MISMATCH:.0f} % apart): the shoulder moved too much "
                      "to be taken as still")
    if not sd <= MAX_TURN_SD:
        return result(turn, sd, 0.0, f"the accelerations fix the upper arm's axis to "
                      f"{np.rad2deg(sd):.1f} deg only (at most {np.rad2deg(MAX_TURN_SD):.1f}"
                      "): the upper arm hardly swings about the shoulder")
    if not abs(turn) <= MAX_TURN:
        return result(turn, sd, 0.0, f"the upper arm's axis found lies {np.rad2deg(turn):.1f}"
                      f" deg from the sensor's x axis (a strap within a few degrees of its "
                      f"bone: at most {np.rad2deg(MAX_TURN):.0f}); the shoulder moved?")
    return result(turn, sd, shrunk_turn(turn, sd))


@dataclass
class InPlaneTurn:
    """A line's turn from a long axis about a flexion axis (:func:`in_plane_turn`).

    Attributes
    ----------
    turn : float
        rad, from ``along`` towards ``across``.
    sd : float
        rad, its standard error from the line's covariance.
    along, across : ndarray (3,)
        Unit vectors: the long axis, and the flexion axis made perpendicular to it
        crossed with it (the plane the turn lies in: a real elbow's flexion axis is
        oblique to the humerus, :func:`~armtrack.tracking.elbow_axes.upper_arm_frame`).
    along_length : float
        The line's component along ``along`` (its units: negative where it points away).
    """

    turn: float
    sd: float
    along: np.ndarray
    across: np.ndarray
    along_length: float

    def turned(self, angle: float) -> np.ndarray:
        """Unit vector (3,): ``along`` turned by ``angle`` (rad) towards ``across``."""
        return np.cos(angle) * self.along + np.sin(angle) * self.across


def in_plane_turn(line: np.ndarray, covariance: np.ndarray, flexion_axis: np.ndarray,
                  long_axis: np.ndarray | None = None) -> InPlaneTurn:
    """How far ``line`` (3,) turns from ``long_axis`` (3,; the sensor's x axis by default)
    about ``flexion_axis`` (3,, unit) made perpendicular to it, the line projected on the
    plane of the turn, all in one sensor's
    frame; its standard error from the line's ``covariance`` (3, 3) (the line's units
    squared)."""
    frame = elbow_axes.upper_arm_frame(
        flexion_axis, np.array([1.0, 0.0, 0.0]) if long_axis is None else long_axis)
    along, across = frame[:, 0], frame[:, 1]
    a, b = line @ along, line @ across
    gradient = (a * across - b * along) / (a * a + b * b)  # d turn / d line
    sd = float(np.sqrt(max(gradient @ covariance @ gradient, 0.0)))
    return InPlaneTurn(float(np.arctan2(b, a)), sd, along, across, float(a))


def shrunk_turn(turn: float, sd: float) -> float:
    """rad, ``turn`` (rad) less :data:`SHRINK` times its standard error ``sd`` (rad, at
    least :data:`TURN_SD_FLOOR`), towards 0 (the soft threshold of :func:`in_plane_axis`)."""
    return float(np.sign(turn) * max(abs(turn) - SHRINK * max(sd, TURN_SD_FLOOR), 0.0))
