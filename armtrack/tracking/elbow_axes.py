"""The elbow's two axes in the sensors' frames, from the motion itself.

The elbow is two hinges in series: flexion about an axis fixed in the upper arm, then
pronation about the forearm's own long axis (the package's arm model,
:mod:`armtrack.simulate.arm`).  With ``j1`` the flexion axis in the upper-arm sensor's
frame and ``j2`` the pronation axis in the forearm sensor's frame, every relative
orientation ``R = R_ua^T R_fa`` (upper-arm sensor from forearm sensor) keeps the angle
between them:

``j1 . (R j2) = sin(axes_angle)``

(the two-degree-of-freedom joint constraint of Laidig et al. 2017, Seel et al. 2014 for
the hinge part).  A real elbow's two axes are not perpendicular: its flexion axis is
oblique to both bones, which gives the straight arm its carrying angle (11.6 +- 3.2 deg in
men, 16.7 +- 2.6 in women, fading with flexion: Van Roy et al. 2005), and the forearm's
share of it is ``axes_angle``, fitted with the axes (prior 0 +- :data:`AXES_ANGLE_SPREAD`).
Flexion alone fixes ``j1``; pronation then fixes ``j2``, and with both the angle.  Where the
forearm hardly pronates, a perpendicular fit would take the pronation axis's part along the
flexion axis from the constraint, which on a real elbow puts it the forearm's share of the
carrying angle off the bone (held at 0 on the simulator's realistic arms, the fit was
refused in all 12 sessions of reaching, the forearm rotation test and shrugging, seeds 0-3,
and the default lost to plain VQF on circles and rectangles); with the angle free that
part stays at its prior, the sensor's x axis or an axes calibration's.  A strap leaves a
sensor's x axis up to 5 degrees off its bone, so the assumed axes (sensor x along the bone,
the flexion axis from the roll calibration) carry that error into flexion, forearm rotation
and the positions; the fitted axes do not, where the motion shows them.

The fit is a Gauss-Newton least-squares problem in four angles (two per axis, tangent to
the assumed axes), with a Gaussian prior about the assumed axes (``prior_spread``): where
the motion says nothing about a direction (no pronation, or no flexion), the assumed axis
stays.  The constraint's samples are weighted as ``duration / correlation_time``
independent ones, since orientation errors are correlated over fractions of a second.

The upper arm's skin lags the humerus's axial rotation (a sensor strapped over the biceps
turns with about 70 % of it: Cutti et al. 2005, the simulator's ``soft_tissue``), so the
flexion axis seen from the upper-arm sensor turns about the arm's long axis by a fraction
of the sensor's own axial twist.  The fit carries that fraction (``skin_twist``: the
twist the sensor misses per radian of its own) as a further parameter, used only where the
motion determines it (its standard error within :data:`SKIN_TWIST_MAX_SD`: humeral
rotation with the elbow bent, as in drawing a circle) and it is a lag of at least
:data:`SKIN_TWIST_MIN`.  It is fitted with the axes (free about their assumed
directions: held, a wrong axis passes for a lag), but whether the axes are used is decided
without it (decided with it, the axes were taken on circles at 100 Hz and made flexion
worse than VQF's).  Where the fit without it is refused (circles, rectangles: the skin's
lag passes for axes 20-30 deg off), the fit with it keeps only its flexion axis
(:attr:`ElbowAxes.lag_flexion_axis`), which sets the upper arm's frame in place of the
rolls' (:func:`~armtrack.tracking.calibration.align_to_elbow_axes`): its forearm axis
within the flexion plane, which nothing fixes where the forearm does not turn, and its
heading, which trades against the lag where the upper arm hangs (a twist about a vertical
arm is a turn about the vertical), follow the parameters' correlations, and taken with them
flexion moved by 2-3 deg per subject either way (``reports/benchmarks.md``, "The elbow's
axes with the skin's lag fitted").

Where the forearm hardly rotates (reaching, drawing) the fit leaves the pronation axis at
its prior within the flexion plane, which is where a strap's tilt shifts flexion
by a constant.  An axes calibration (:mod:`armtrack.tracking.axes_calibration`: a recording
with the forearm rotated, of the same straps) then gives the prior, with its covariance:
:func:`calibrated_elbow_axes` (realistic profile, 25 Hz, 10 seeds: flexion 1.8 deg against
3.0 deg on reaching; ``reports/benchmarks.md``).

qmt's hinge-axis estimate (Olsson et al. 2020, ``qmt.jointAxisEstHingeOlsson``, from acc
and gyr) was measured in this fit's place (``reports/benchmarks.md``, "qmt's estimators in
armtrack's place"; realistic profile, 25 Hz, 10 right arms): a hinge's estimator, it finds
the pronation axis where the forearm turns (81 deg off the flexion axis in the forearm
rotation test) and is 14 deg off on circles, against 3.3-5.1 deg for the axes used here; its
frames were worse in 15 of 16 task and metric cells.

What the elbow's motion leaves unobservable: the upper arm's long axis within the flexion
plane (a constant flexion offset; it is taken from the sensor's x axis, made perpendicular
to ``j1``, turned as the accelerations show where the upper arm swings about the shoulder,
:mod:`armtrack.tracking.lever_arms`, unless an axes calibration found it in the shoulder's
internal/external rotation test: :mod:`armtrack.tracking.upper_arm_axis`) and the zero of
forearm rotation (the start pose's, as before).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from armtrack.core.rotations import axis_turn, quat_conjugate, quat_multiply, quat_rotate

#: rad, S.D. of each axis about its assumed direction (a strap within ~5 deg of its bone)
PRIOR_SPREAD = 0.05
#: rad, S.D. of one sample of the constraint (orientation errors of about a degree)
CONSTRAINT_NOISE = 0.02
#: rad, least S.D. of an axis given by a calibration (keeps its prior well conditioned)
PRIOR_FLOOR = np.deg2rad(0.1)
#: s, over which the constraint's errors are correlated
CORRELATION_TIME = 0.5
#: samples the fit uses at most (evenly spaced)
MAX_SAMPLES = 3000
#: s of the first gap-free stretch the axes are fitted on
FIT_DURATION = 240.0
#: rad, S.D. of the forearm's constant heading error fitted with the axes (a field gradient
#: of 15 uT/m across the 0.3 m between the sensors turns a 20 uT horizontal field by ~10 deg)
HEADING_SPREAD = 0.15
#: the fit is used only within this many prior S.D.s of the assumed axes and heading ...
PLAUSIBLE_SPREADS = 3.0
#: ... and when its two halves agree within this (rad) on each axis: the axes belong to the
#: mounting, so a fit that changes with the motion is fitting something else (skin sliding
#: over the bone, a field that varies along the path)
HALVES_AGREEMENT = np.deg2rad(3.0)
#: ... and when it leaves at most this fraction of the constraint's RMS with the assumed
#: axes (the heading fitted in both): a fit that explains little more than the assumed
#: axes is fitting the orientation errors, not the mounting
RESIDUAL_GAIN = 0.6
#: S.D. of the skin's missed twist per radian of the sensor's own (a skin that follows 70 %
#: of the bone misses 0.43 rad per radian the sensor turns; 0.5 lets it be found from 0)
SKIN_TWIST_SPREAD = 0.5
#: the missed twist is used only when the fit determines it to this standard error (where
#: the humerus hardly rotates with the elbow bent, it is 0.2-0.5 and the fit is not used)
SKIN_TWIST_MAX_SD = 0.05
#: ... and only a lag of at least this (a skin that follows at most 91 % of the bone): a
#: real elbow is not an exact pair of hinges, and the constraint's misfit can pass for a
#: small lag (IMUs synthesised from the racing markers, which have no skin lag of their
#: own: -0.04 +- 0.006)
SKIN_TWIST_MIN = 0.1
#: rad: the pronation axis counts as shown by the motion where its standard error in its
#: least determined direction is within this (a forearm rotation test gives 0.9-1.2 deg, a
#: reaching session 2.8 deg, which is the prior's: nothing shown); a refused fit's pronation
#: axis then still sets the forearm's frame, and an axes calibration needs it
PRONATION_AXIS_SD_MAX = np.deg2rad(1.5)
#: rad, S.D. of the angle between the axes off perpendicular (the forearm's share of the
#: carrying angle, of which the whole is 7-22 deg: Atkinson and Elftman 1945, Van Roy et al.
#: 2005): wide, so that the motion decides where it shows it
AXES_ANGLE_SPREAD = 0.1


@dataclass
class ElbowAxes:
    """The elbow's axes, each in its sensor's frame.

    Attributes
    ----------
    flexion_axis : ndarray (3,)
        Unit vector, upper-arm sensor frame: the flexion axis (lateral in the start pose).
    pronation_axis : ndarray (3,)
        Unit vector, forearm sensor frame: the forearm's long axis, pointing distally.
    flexion_change, pronation_change : float
        rad, how far each moved from its assumed direction.
    residual : float
        rad, RMS of ``j1 . (R j2)`` over the fitted samples.
    samples : int
        Samples fitted.
    heading : float
        rad, the forearm estimate's heading error relative to the upper arm's (constant;
        turning the forearm by ``-heading`` about the vertical removes it).
    prior_residual : float
        rad, RMS of the constraint with the assumed axes (the heading fitted alone; NaN
        until :func:`checked_elbow_axes` measures it).
    halves_disagree : float
        rad, the larger angle between the axes fitted on each half of the samples (NaN
        until :func:`checked_elbow_axes` measures it).
    halves_apart : float
        The same in standard deviations of the halves' fits (:func:`halves_apart`; NaN
        until :func:`checked_elbow_axes` measures it).
    plausible : bool
        The fit stays within :data:`PLAUSIBLE_SPREADS` prior S.D.s and its halves agree
        (:func:`checked_elbow_axes`); only then are the axes used.
    skin_twist : float
        rad per rad: the twist about the upper arm's long axis the upper-arm sensor misses
        per radian of its own axial twist (the skin's lag behind the humerus); 0 where it
        was not fitted or not determined.
    skin_twist_sd : float
        Its standard error (NaN where it was not fitted).
    flexion_axis_sd, pronation_axis_sd : float
        rad, the fit's standard error of each axis in its least determined direction (the
        Gauss-Newton covariance, prior included: at most ``prior_spread`` where the motion
        says nothing); NaN where nothing was fitted.
    flexion_axis_covariance, pronation_axis_covariance : ndarray (3, 3) or None
        rad^2, each axis's covariance in its sensor's frame (rank 2); None where nothing
        was fitted.
    origin : str
        ``fitted`` (this recording alone), ``calibration`` (an axes calibration's axes, only
        the heading fitted) or ``calibration and recording`` (this recording's fit, the
        calibration its prior): :func:`calibrated_elbow_axes`.
    upper_arm_axis : ndarray (3,) or None
        Unit vector, upper-arm sensor frame: the humerus's long axis, where an axes
        calibration found it (:mod:`armtrack.tracking.upper_arm_axis`); None: the sensor's x
        axis is taken (:func:`segment_frames`).
    refused : str
        Why :func:`checked_elbow_axes` found the fit unfit for use, in one line (empty where
        it is used or was not checked).
    lag_flexion_axis : ndarray (3,) or None
        Unit vector, upper-arm sensor frame: the flexion axis of the fit with the skin's lag
        (:func:`checked_elbow_axes`), where the lag is shown and that fit stays within
        :data:`PLAUSIBLE_SPREADS` of the assumed axes and heading; None elsewhere.  Where
        the fit without the lag is refused (circles, rectangles: the humerus turns under the
        skin with the elbow bent), it sets the upper arm's frame in place of the rolls'
        (:func:`~armtrack.tracking.calibration.align_to_elbow_axes`).
    axes_angle : float
        rad, how far the forearm's axis leans off the plane perpendicular to the flexion
        axis, towards it (the forearm's share of the carrying angle; 0 where it was held).
    pronation_shown : bool
        A refused fit whose pronation axis the motion fixed all the same (the forearm
        rotated with the elbow held bent, where the flexion axis and the axes' angle trade
        against each other and the flexion axis is refused): it then sets the forearm's
        frame (:func:`~armtrack.tracking.calibration.align_to_elbow_axes`).
    """

    flexion_axis: np.ndarray
    pronation_axis: np.ndarray
    flexion_change: float
    pronation_change: float
    residual: float
    samples: int
    heading: float = 0.0
    prior_residual: float = float("nan")
    halves_disagree: float = float("nan")
    halves_apart: float = float("nan")
    plausible: bool = False
    skin_twist: float = 0.0
    skin_twist_sd: float = float("nan")
    flexion_axis_sd: float = float("nan")
    pronation_axis_sd: float = float("nan")
    flexion_axis_covariance: np.ndarray | None = None
    pronation_axis_covariance: np.ndarray | None = None
    origin: str = "fitted"
    upper_arm_axis: np.ndarray | None = None
    refused: str = ""
    lag_flexion_axis: np.ndarray | None = None
    axes_angle: float = 0.0
    pronation_shown: bool = False


def _tangent_basis(axis: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) perpendicular to ``axis`` and to each other."""
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    first = np.cross(axis, helper)
    first /= np.linalg.norm(first)
    return np.stack([first, np.cross(axis, first)])


def _turned(axis: np.ndarray, basis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """``axis`` turned by the small angles (2,) along ``basis`` (exact on the sphere)."""
    step = angles @ basis
    size = np.linalg.norm(step)
    if size == 0.0:
        return axis.copy()
    return np.cos(size) * axis + np.sin(size) * step / size


def fit_elbow_axes(upper_arm_sensor: np.ndarray, forearm_sensor: np.ndarray,
                   flexion_prior: np.ndarray, pronation_prior: np.ndarray, fs: float, *,
                   prior_spread: float = PRIOR_SPREAD,
                   constraint_noise: float = CONSTRAINT_NOISE,
                   correlation_time: float = CORRELATION_TIME,
                   max_samples: int = MAX_SAMPLES,
                   heading_spread: float | None = None,
                   upper_arm_twist: np.ndarray | None = None,
                   skin_twist_spread: float = SKIN_TWIST_SPREAD,
                   prior_covariances: tuple | None = None,
                   axes_angle_spread: float | None = AXES_ANGLE_SPREAD) -> ElbowAxes:
    """Fit the flexion and pronation axes to the elbow's two-degree-of-freedom constraint.

    Parameters
    ----------
    upper_arm_sensor, forearm_sensor : ndarray (N, 4)
        ``world_from_sensor`` quaternions on a shared heading (NaN rows are skipped).
    flexion_prior : ndarray (3,)
        Assumed flexion axis, upper-arm sensor frame (unit).
    pronation_prior : ndarray (3,)
        Assumed forearm long axis, forearm sensor frame (unit).
    fs : float
        Hz.
    prior_spread, constraint_noise : float
        rad, S.D. of the axes about their assumed directions and of one constraint sample.
    correlation_time : float
        s; the samples count as ``N / (fs correlation_time)`` independent ones.
    max_samples : int
        Evenly spaced samples fitted at most.
    heading_spread : float, optional
        rad, S.D. of the forearm's constant heading error; not fitted when not given.
    upper_arm_twist : ndarray (N,), optional
        rad, the upper-arm sensor's axial twist since the start
        (:func:`~armtrack.core.rotations.axial_twist` of its x axis); when given, the
        fraction of it the skin misses is fitted too (prior S.D. ``skin_twist_spread``).
    prior_covariances : (ndarray (3, 3), ndarray (3, 3)), optional
        rad^2, the flexion and the pronation prior's covariances in their sensors' frames
        (an axes calibration's, :func:`calibrated_elbow_axes`), in place of the isotropic
        ``prior_spread``.
    axes_angle_spread : float or None
        rad, S.D. of the angle between the axes off perpendicular (fitted about 0); None
        holds them perpendicular.

    Returns
    -------
    ElbowAxes
    """
    flexion_prior = np.asarray(flexion_prior, dtype=float)
    pronation_prior = np.asarray(pronation_prior, dtype=float)
    ok = np.all(np.isfinite(upper_arm_sensor), axis=1) & np.all(np.isfinite(forearm_sensor),
                                                                 axis=1)
    rows = np.flatnonzero(ok)
    rows = rows[::max(1, int(np.ceil(len(rows) / max_samples)))]
    if len(rows) < 10:
        return ElbowAxes(flexion_prior, pronation_prior, 0.0, 0.0, float("nan"), len(rows))
    upper, fore = upper_arm_sensor[rows], forearm_sensor[rows]
    independent = max(1.0, ok.sum() / (fs * correlation_time))
    scale = np.sqrt(independent / len(rows)) / constraint_noise
    basis_1, basis_2 = _tangent_basis(flexion_prior), _tangent_basis(pronation_prior)
    twist = None if upper_arm_twist is None else np.asarray(upper_arm_twist, dtype=float)[rows]
    if twist is not None:
        twist = np.where(np.isfinite(twist), twist, 0.0)  # x straight up: no twist known

    spreads = np.array([prior_spread] * 4 + ([heading_spread] if heading_spread else [])
                       + ([axes_angle_spread] if axes_angle_spread else [])
                       + ([skin_twist_spread] if twist is not None else []))
    heading_at = 4 if heading_spread else None
    angle_at = 4 + bool(heading_spread) if axes_angle_spread else None

    def constraint(x):
        flexion_axis = _turned(flexion_prior, basis_1, x[:2])
        # a sensor that missed part of the twist: turned about its x by the rest, as
        # calibration.segments turns it
        sensor = upper if twist is None else quat_multiply(upper, axis_turn(x[-1] * twist, 0))
        j1 = quat_rotate(sensor, flexion_axis)
        j2 = quat_rotate(fore, _turned(pronation_prior, basis_2, x[2:4]))
        if heading_at:  # the forearm's heading error: turn it back about the vertical
            c, s = np.cos(x[heading_at]), np.sin(x[heading_at])
            j2 = np.column_stack([c * j2[:, 0] + s * j2[:, 1], -s * j2[:, 0] + c * j2[:, 1],
                                  j2[:, 2]])
        across = np.einsum("ij,ij->i", j1, j2)
        return across if angle_at is None else across - np.sin(x[angle_at])

    # the axes' prior: isotropic about the assumed axes, or (an axes calibration of the
    # same mounting) the calibration's own covariance, in this fit's tangent bases
    whitening = None
    if prior_covariances is not None:
        whitening = np.diag(1.0 / spreads)
        for block, basis, cov in ((slice(0, 2), basis_1, prior_covariances[0]),
                                  (slice(2, 4), basis_2, prior_covariances[1])):
            tangent = basis @ np.asarray(cov, dtype=float) @ basis.T + PRIOR_FLOOR**2 * np.eye(2)
            whitening[block, block] = np.linalg.inv(np.linalg.cholesky(tangent))

    def residuals(x):
        prior = x / spreads if whitening is None else whitening @ x
        return np.concatenate([scale * constraint(x), prior])

    solution = least_squares(residuals, np.zeros(len(spreads)), method="lm")
    x = solution.x
    j1 = _turned(flexion_prior, basis_1, x[:2])
    j2 = _turned(pronation_prior, basis_2, x[2:4])
    covariance = _covariance(solution.jac)
    axes = ElbowAxes(j1, j2, float(np.linalg.norm(x[:2])), float(np.linalg.norm(x[2:4])),
                     float(np.sqrt(np.mean(constraint(x) ** 2))), len(rows),
                     float(x[heading_at]) if heading_at else 0.0,
                     flexion_axis_sd=_largest_sd(covariance, slice(0, 2)),
                     pronation_axis_sd=_largest_sd(covariance, slice(2, 4)),
                     flexion_axis_covariance=_axis_covariance(covariance, slice(0, 2), basis_1),
                     pronation_axis_covariance=_axis_covariance(covariance, slice(2, 4),
                                                                basis_2),
                     axes_angle=float(x[angle_at]) if angle_at is not None else 0.0)
    if twist is None:
        return axes
    index = len(x) - 1
    return replace(axes, skin_twist=float(x[-1]),
                   skin_twist_sd=float(np.sqrt(max(covariance[index, index], 0.0)))
                   if covariance is not None else float("inf"))


def _covariance(jacobian: np.ndarray) -> np.ndarray | None:
    """The Gauss-Newton covariance ``(J^T J)^-1`` of a least-squares fit whose residuals
    are already in units of their S.D. (None where it is singular)."""
    try:
        return np.linalg.inv(jacobian.T @ jacobian)
    except np.linalg.LinAlgError:
        return None


def _axis_covariance(covariance: np.ndarray | None, block: slice,
                     basis: np.ndarray) -> np.ndarray | None:
    """rad^2, (3, 3): an axis's covariance in its sensor's frame, from that of its two
    tangent angles (rank 2: nothing along the axis itself)."""
    if covariance is None:
        return None
    return basis.T @ covariance[block, block] @ basis


def _largest_sd(covariance: np.ndarray | None, block: slice) -> float:
    """rad, the standard error of a pair of tangent angles in their least determined
    direction (the larger eigenvalue of their covariance block)."""
    if covariance is None:
        return float("inf")
    return float(np.sqrt(max(np.linalg.eigvalsh(covariance[block, block])[-1], 0.0)))


def checked_elbow_axes(upper_arm_sensor: np.ndarray, forearm_sensor: np.ndarray,
                       flexion_prior: np.ndarray, pronation_prior: np.ndarray, fs: float, *,
                       prior_spread: float = PRIOR_SPREAD,
                       heading_spread: float = HEADING_SPREAD,
                       upper_arm_twist: np.ndarray | None = None) -> ElbowAxes:
    """:func:`fit_elbow_axes` (with the heading) on all samples and on each half, and
    whether the fit can be used (:attr:`ElbowAxes.plausible`); arguments as there.

    With ``upper_arm_twist`` the skin's missed twist is then fitted with the axes and the
    heading (the fit on all samples again, with one more parameter), and kept where the
    motion determines it (standard error within :data:`SKIN_TWIST_MAX_SD`) and shows a lag
    of at least :data:`SKIN_TWIST_MIN` (skin does not turn further than its bone).  Whether
    the axes are used does not depend on it; that fit's flexion axis is kept too
    (:attr:`ElbowAxes.lag_flexion_axis`), for where they are not."""
    options = {"prior_spread": prior_spread, "heading_spread": heading_spread}
    axes = fit_elbow_axes(upper_arm_sensor, forearm_sensor, flexion_prior, pronation_prior, fs,
                          **options)
    disagree, apart, pronation = _halves(upper_arm_sensor, forearm_sensor, flexion_prior,
                                         pronation_prior, fs, options)
    held = fit_elbow_axes(upper_arm_sensor, forearm_sensor, flexion_prior, pronation_prior, fs,
                          prior_spread=1e-9, heading_spread=heading_spread)
    axes = replace(axes, prior_residual=held.residual, halves_disagree=disagree,
                   halves_apart=apart)
    refused = _refusal(axes, prior_spread, heading_spread)
    axes = replace(axes, plausible=not refused, refused=refused,
                   pronation_shown=bool(refused and _pronation_shown(axes, pronation,
                                                                     prior_spread)))
    if upper_arm_twist is None:
        return axes
    # with the axes free about their assumed directions: held, a wrong axis would pass for
    # a lag, and its standard error would not show it
    lag = fit_elbow_axes(upper_arm_sensor, forearm_sensor, flexion_prior, pronation_prior, fs,
                         **options, upper_arm_twist=upper_arm_twist)
    shown = _lag_shown(lag)
    return replace(axes, skin_twist=lag.skin_twist if shown else 0.0,
                   skin_twist_sd=lag.skin_twist_sd,
                   lag_flexion_axis=lag.flexion_axis if shown and _near_prior(
                       lag, prior_spread, heading_spread) else None)


def _halves(upper_arm_sensor, forearm_sensor, flexion_prior, pronation_prior, fs,
            options: dict) -> tuple[float, float, float]:
    """The axes fitted on each half of the samples (``options`` of :func:`fit_elbow_axes`):
    the larger angle between them (rad), how many standard deviations apart they are
    (:func:`halves_apart`) and the angle between their pronation axes (rad)."""
    half = len(upper_arm_sensor) // 2
    first, second = (fit_elbow_axes(upper_arm_sensor[rows], forearm_sensor[rows],
                                    flexion_prior, pronation_prior, fs, **options)
                     for rows in (slice(0, half), slice(half, None)))
    pronation = _angle(first.pronation_axis, second.pronation_axis)
    disagree = max(_angle(first.flexion_axis, second.flexion_axis), pronation)
    return disagree, halves_apart(first, second), pronation


def _refusal(axes: ElbowAxes, prior_spread: float, heading_spread: float) -> str:
    """Why a fit with its halves and held residual measured is not to be used, in one
    line for the user (empty: it is): the first of :func:`checked_elbow_axes`'s checks it
    fails."""
    if not _near_prior(axes, prior_spread, heading_spread):
        limit = np.rad2deg(PLAUSIBLE_SPREADS * prior_spread)
        if not np.isfinite(axes.residual):
            return "the fit found no axes (too few samples without gaps)"
        change = np.rad2deg(max(axes.flexion_change, axes.pronation_change))
        if change > limit:
            return (f"the fitted axes lie up to {change:.2f} deg from the sensor axes "
                    f"(a strap within a few degrees of its bone: at most {limit:.1f})")
        if not _angle_plausible(axes):
            return (f"the fitted axes are {np.rad2deg(abs(axes.axes_angle)):.1f} deg off "
                    "perpendicular (the forearm's share of a carrying angle: at most "
                    f"{np.rad2deg(PLAUSIBLE_SPREADS * AXES_ANGLE_SPREAD):.0f})")
        return (f"the forearm's fitted heading error, {np.rad2deg(abs(axes.heading)):.0f} "
                f"deg, is beyond {np.rad2deg(PLAUSIBLE_SPREADS * heading_spread):.0f}")
    if not axes.halves_disagree <= HALVES_AGREEMENT:
        # one digit more than the limit's, so that a value just beyond it does not read as it
        return (f"the recording's two halves give axes {np.rad2deg(axes.halves_disagree):.2f}"
                f" deg apart (at most {np.rad2deg(HALVES_AGREEMENT):.1f}): the fit follows "
                "the motion, not the straps (skin sliding over the bone, say)")
    if not axes.residual <= RESIDUAL_GAIN * axes.prior_residual:
        return (f"the fitted axes leave {axes.residual / axes.prior_residual:.3f} of the "
                f"sensor axes' misfit of the elbow's constraint (at most {RESIDUAL_GAIN:.2f})"
                ": they explain little more than the sensor axes do")
    return ""


def _near_prior(axes: ElbowAxes, prior_spread: float, heading_spread: float) -> bool:
    """A finite fit whose axes and heading stay within :data:`PLAUSIBLE_SPREADS` of their
    priors' spreads."""
    limit = PLAUSIBLE_SPREADS * prior_spread
    return bool(np.isfinite(axes.residual) and axes.flexion_change <= limit
                and axes.pronation_change <= limit and _angle_plausible(axes)
                and abs(axes.heading) <= PLAUSIBLE_SPREADS * heading_spread)


def _angle_plausible(axes: ElbowAxes) -> bool:
    """Whether the fitted axes' angle off perpendicular stays within
    :data:`PLAUSIBLE_SPREADS` of its prior's spread."""
    return bool(abs(axes.axes_angle) <= PLAUSIBLE_SPREADS * AXES_ANGLE_SPREAD)


def _pronation_shown(axes: ElbowAxes, halves_apart_rad: float, prior_spread: float) -> bool:
    """Whether a refused fit's pronation axis can still set the forearm's frame: the motion
    fixes it (standard error within :data:`PRONATION_AXIS_SD_MAX` in every direction), it
    stays within :data:`PLAUSIBLE_SPREADS` of the sensor's x axis, and the halves' pronation
    axes (``halves_apart_rad``, rad) agree within :data:`HALVES_AGREEMENT`."""
    return bool(np.isfinite(axes.residual) and axes.pronation_axis_sd <= PRONATION_AXIS_SD_MAX
                and _angle_plausible(axes)
                and axes.pronation_change <= PLAUSIBLE_SPREADS * prior_spread
                and halves_apart_rad <= HALVES_AGREEMENT)


def _lag_shown(lag: ElbowAxes) -> bool:
    """Whether a fit with the skin's lag determines it (standard error within
    :data:`SKIN_TWIST_MAX_SD`) and finds one (at least :data:`SKIN_TWIST_MIN`)."""
    return bool(lag.skin_twist_sd <= SKIN_TWIST_MAX_SD and lag.skin_twist >= SKIN_TWIST_MIN)


def fit_holds(axes: ElbowAxes, *, prior_spread: float = PRIOR_SPREAD,
              heading_spread: float = HEADING_SPREAD) -> bool:
    """Whether a fit of :func:`checked_elbow_axes` may serve as an axes calibration: its
    checks, but with the halves compared in their standard deviations
    (:attr:`ElbowAxes.halves_apart`) instead of degrees, and without the residual's gain,
    since a calibration hands on its covariance too: a forearm rotation test shows the
    forearm's axis, and the flexion axis in one direction only (there its halves may differ
    by 4 deg, both uncertain by 3), and where the straps sit on the bones the fit explains
    no more than the sensor axes do, and confirms them.  A fit refused all the same may serve
    where its pronation axis was shown (:attr:`ElbowAxes.pronation_shown`): on a real elbow
    the forearm rotation test leaves the flexion axis to trade against the axes' angle,
    up to the humerus's share of the carrying angle off the sensor's (its covariance says
    how little the test fixed it).
    """
    return axes.pronation_shown or (_near_prior(axes, prior_spread, heading_spread) and bool(
        axes.halves_apart <= PLAUSIBLE_SPREADS))


def calibrated_elbow_axes(upper_arm_sensor: np.ndarray, forearm_sensor: np.ndarray,
                          prior: ElbowAxes, fs: float, *,
                          heading_spread: float = HEADING_SPREAD,
                          upper_arm_twist: np.ndarray | None = None) -> ElbowAxes:
    """The elbow's axes of a recording made with the mounting of an axes calibration.

    A calibration recording (the forearm rotated, the elbow flexed: ``armtrack
    calibrate-axes``) shows the forearm's long axis, which a recording with little pronation
    cannot (reaching, drawing: the fit leaves it at its prior in one direction).  Here the
    recording's own fit takes the calibration's axes as its prior, with the calibration's
    covariance (so the recording refines only the directions it shows, the flexion axis
    mostly); it is used where it is plausible against that prior: within
    :data:`PLAUSIBLE_SPREADS` standard deviations (Mahalanobis, each axis), heading within
    as many of its spread, both halves agreeing within :data:`HALVES_AGREEMENT`.  Otherwise
    the calibration's axes are held and only the forearm's heading error (the recording's
    own) is fitted: on a humerus rotating with the elbow bent (circles), the skin's lag
    passes for other axes.  Where the skin's lag is shown (as :func:`checked_elbow_axes`
    finds it), the heading is the one fitted with it: without it, the lag passes for a
    heading error too (circles: 2-5 deg against under 1), which turns the forearm off the
    upper arm and shifts flexion by 1-2 deg.

    Parameters
    ----------
    upper_arm_sensor, forearm_sensor : ndarray (N, 4)
        ``world_from_sensor`` quaternions on a shared heading.
    prior : ElbowAxes
        The calibration's axes and their covariances (sensor frames).
    fs : float
        Hz.
    heading_spread : float
        rad, S.D. of the forearm's constant heading error.
    upper_arm_twist : ndarray (N,), optional
        rad, the upper-arm sensor's axial twist since the start: the skin's missed twist is
        then fitted as :func:`checked_elbow_axes` does.

    Returns
    -------
    ElbowAxes
        ``plausible`` True (the axes are used), ``origin`` saying which.
    """
    covariances = (prior.flexion_axis_covariance, prior.pronation_axis_covariance)
    options = {"heading_spread": heading_spread, "prior_covariances": covariances}
    j1, j2 = prior.flexion_axis, prior.pronation_axis
    axes = fit_elbow_axes(upper_arm_sensor, forearm_sensor, j1, j2, fs, **options)
    disagree, apart, _ = _halves(upper_arm_sensor, forearm_sensor, j1, j2, fs, options)
    held = fit_elbow_axes(upper_arm_sensor, forearm_sensor, j1, j2, fs, prior_spread=1e-9,
                          heading_spread=heading_spread)
    within = all(_mahalanobis(fitted, assumed, covariance) <= PLAUSIBLE_SPREADS
                 for fitted, assumed, covariance in ((axes.flexion_axis, j1, covariances[0]),
                                                     (axes.pronation_axis, j2,
                                                      covariances[1])))
    refined = bool(np.isfinite(axes.residual) and within and disagree <= HALVES_AGREEMENT
                   and abs(axes.heading) <= PLAUSIBLE_SPREADS * heading_spread)
    chosen = replace(axes, origin="calibration and recording") if refined else replace(
        held, origin="calibration", flexion_axis_covariance=covariances[0],
        pronation_axis_covariance=covariances[1])
    chosen = replace(chosen, prior_residual=held.residual, halves_disagree=disagree,
                     halves_apart=apart, plausible=True, upper_arm_axis=prior.upper_arm_axis)
    if upper_arm_twist is None:
        return chosen
    # the lag with the axes as used: refined, about the calibration; held, at it
    lag = fit_elbow_axes(upper_arm_sensor, forearm_sensor, j1, j2, fs,
                         **(options if refined else {"heading_spread": heading_spread,
                                                     "prior_spread": 1e-9}),
                         upper_arm_twist=upper_arm_twist)
    if not _lag_shown(lag):
        return replace(chosen, skin_twist=0.0, skin_twist_sd=lag.skin_twist_sd)
    # where the skin lags, the fit without the lag takes it for a heading error (circles:
    # 2-5 deg, against under 1 with it), which turns the forearm off the upper arm
    return replace(chosen, heading=lag.heading, skin_twist=lag.skin_twist,
                   skin_twist_sd=lag.skin_twist_sd)


def halves_apart(first: ElbowAxes, second: ElbowAxes) -> float:
    """How many standard deviations apart two fits' axes are (the larger of the two axes;
    their covariances summed): halves that disagree only where neither is determined are
    not apart."""
    distances = []
    for axis in ("flexion_axis", "pronation_axis"):
        a, b = getattr(first, axis), getattr(second, axis)
        ca, cb = (getattr(f, f"{axis}_covariance") for f in (first, second))
        if ca is None or cb is None:
            return float("inf")
        distances.append(_mahalanobis(b, a, ca + cb))
    return max(distances)


def _mahalanobis(fitted: np.ndarray, assumed: np.ndarray, covariance: np.ndarray) -> float:
    """How many standard deviations (of the rank-2 ``covariance``, rad^2) the unit axis
    ``fitted`` lies from ``assumed``."""
    basis = _tangent_basis(assumed)
    step = basis @ (fitted - assumed)
    spread = basis @ covariance @ basis.T + PRIOR_FLOOR**2 * np.eye(2)
    return float(np.sqrt(step @ np.linalg.solve(spread, step)))


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.arccos(np.clip(a @ b, -1.0, 1.0)))


def upper_arm_frame(flexion_axis: np.ndarray, long_axis: np.ndarray) -> np.ndarray:
    """``sensor_from_segment`` (3, 3) of the upper arm: x the long axis (3,), z the flexion
    axis (3,) made perpendicular to it, y their cross product (both unit vectors in the
    upper-arm sensor's frame; columns: the segment's x, y, z).

    The long axis is kept and the flexion axis bent to it, not the other way round: a real
    elbow's flexion axis leans off the humerus's normal by the humerus's share of the
    carrying angle (its trochlea reaches further down than its capitellum), so a long axis
    made perpendicular to the flexion axis would be that far off the bone, where the
    sensor's x axis is within a strap's tilt of it (realistic profile, 25 Hz, 10 seeds, with
    the axes' angle fitted too: wrist on circles 0.83 cm, against 0.92 with the long axis
    made perpendicular and the axes held perpendicular; VQF's 0.85).
    """
    x = np.asarray(long_axis, dtype=float)
    x = x / np.linalg.norm(x)
    z = flexion_axis - x * (flexion_axis @ x)
    z = z / np.linalg.norm(z)
    return np.column_stack([x, np.cross(z, x), z])


def segment_frames(axes: ElbowAxes, upper_arm_long_axis: np.ndarray,
                   upper_arm_sensor_start: np.ndarray,
                   forearm_sensor_start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both segments' frames in their sensors' frames, from the fitted axes.

    Upper arm: x the given long axis, z the flexion axis made perpendicular to it
    (:func:`upper_arm_frame`).
    Forearm: x the pronation axis; z the upper arm's z in the start pose (mean over the
    given start quaternions (M, 4)) made perpendicular to x, so that forearm rotation is 0
    in the start pose.

    Returns
    -------
    upper_arm, forearm : ndarray (3, 3)
        ``sensor_from_segment`` rotation matrices (columns: the segment's x, y, z axes in
        the sensor frame).
    """
    z_ua = axes.flexion_axis
    upper = upper_arm_frame(z_ua, upper_arm_long_axis)
    x_fa = axes.pronation_axis
    relative = quat_multiply(quat_conjugate(forearm_sensor_start), upper_arm_sensor_start)
    z_fa = np.nanmean(quat_rotate(relative, z_ua), axis=0)  # forearm sensor frame
    z_fa = z_fa - x_fa * (z_fa @ x_fa)
    z_fa /= np.linalg.norm(z_fa)
    fore = np.column_stack([x_fa, np.cross(z_fa, x_fa), z_fa])
    return upper, fore
