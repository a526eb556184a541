"""The forearm's heading relative to the upper arm, without a magnetometer (6D).

Without a magnetometer each sensor's orientation filter keeps a heading of its own: the
two sensors' world frames differ by a turn about the vertical, set by how each sensor
started (8-80 deg on the robustness matrix's subjects) and drifting with the gyroscopes'
bias.  In the static start both segments hang, and that turn looks like the sensors'
relative roll, which is how the start calibration takes it (:mod:`armtrack.tracking.
calibration`); once the forearm leaves the vertical, the turn puts it where it is not:
before this module a 6D recording of reaching had flexion errors of 17-21 deg RMS where
the same recording with its magnetometers had 0.3-2.8 (``reports/benchmarks.md``).

The elbow shows the turn.  It is two hinges in series (:mod:`armtrack.tracking.
elbow_axes`): its flexion axis, fixed in the upper arm, stays perpendicular to the
forearm's long axis whatever the pronation (the two-degree-of-freedom constraint of
Laidig et al. 2017).  Where the forearm is off the vertical, turning it about the vertical
breaks that, so the turn that keeps it is the heading error.

The estimate, in windows of :data:`WINDOW_DURATION` s every :data:`WINDOW_STEP` s of
each gap-free stretch (the error drifts over tens of seconds):

- the constraint's RMS over a grid of headings, the upper-arm roll found again for each
  (the flexion lean, :class:`~armtrack.tracking.calibration.FlexionLean`, as the start
  calibration finds it), and over a grid of the upper-arm skin's missed twist
  (:data:`SKIN_TWISTS`: where the humerus rotates with the elbow bent, the skin's lag
  otherwise passes for a heading error, as :mod:`~armtrack.tracking.elbow_axes` models
  it); samples whose flexion would pass the human elbow's range (:data:`FLEXION_LIMIT`) are
  penalised: the heading turned by 180 deg (the roll found again, so turned too) keeps the
  constraint exactly, but folds an elevated arm's elbow past 150 deg;
- the window whose best heading stands clearest (the ratio of its other valleys' cost to
  its best's, its clarity, at least :data:`CLARITY`) anchors the path, and the other
  windows follow their neighbour within :data:`FOLLOW_RANGE`; each window's heading
  belongs to the mean time of its samples that show it, between those the heading is
  interpolated, beyond them held (the ends of a recording, and through pauses);
- where no window stands that clear, the clearest of those whose upper arm moves (its
  long axis spread by :data:`MIN_UPPER_SPREAD` or more) anchors the path all the same,
  marked ambiguous (:attr:`RelativeHeading.ambiguous`; the tracker warns): a heading and
  its mirror nearly tie there, and taking the better of the two was measured to beat
  keeping the hinge correction (below);
- where the upper arm hardly moves, no unclear window anchors: with the upper arm still, a
  turn about the vertical keeps the constraint at two headings exactly (any heading, with
  the upper arm vertical), so nothing in the motion tells them apart (the forearm rotation
  test: the best of the two was a toss, wrong by 17 deg of flexion on 4 of 10 seeds of the
  ideal profile);
- where no window anchors, nothing is estimated (also where no window shows the heading:
  the forearm hardly leaves the vertical, as in shrugging) and the caller keeps what it
  had (:func:`armtrack.tracking.calibration.hinge_heading_correction`).

Anchoring on an unclear window where the upper arm moves, rather than keeping the hinge
correction there, was measured (realistic profile, 10 seeds; ``reports/benchmarks.md``,
"Without a magnetometer"): flexion on circles 10.9 -> 9.7 deg at 25 Hz and 13.8 -> 6.0 at
100 Hz, on rectangles 9.6 -> 4.7 and 15.3 -> 4.5 (one session 49 -> 4.3 deg, another 6.4 ->
24.1).  On IMUs synthesised from the real wheelchair-racing markers, 6D: flexion 29 -> 1.8
deg and forearm rotation 71 -> 3.5 deg (with magnetometers 0.9 and 1.7).

qmt's ``headingCorrection`` (Laidig's own implementation, 2-DOF ``euler`` constraint; its
``gyro`` and ``combined`` constraints fail inside qmt 0.2.4) was measured in its place
(``reports/benchmarks.md``, "qmt's estimators in armtrack's place"; realistic profile, 25 Hz,
10 right arms): it left the forearm's rotation 16-121 deg off where this module leaves 3-11,
even given the truth's axes; given them (no recording does), its flexion was 3.7-4.9 deg,
better than this module's on circles, rectangles and the forearm rotation test.  On IMUs
synthesised from the racing markers it gave flexion 11-37 deg and forearm rotation 76-101
deg, whatever the window's alignment and length.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from armtrack.core.errors import ArmtrackWarning
from armtrack.core.rotations import axis_turn, quat_conjugate, quat_multiply, quat_rotate
from armtrack.tracking import calibration
from armtrack.tracking.kinematics import segment_axis

#: s, each window's length, and how far the next one starts
WINDOW_DURATION = 20.0
WINDOW_STEP = 10.0
#: samples of a window the constraint is evaluated on at most (evenly spaced)
WINDOW_SAMPLES = 500
#: the forearm's horizontal share (sine of its angle from the vertical) above which a
#: sample shows the heading (30 deg off the vertical)
MIN_HORIZONTAL = 0.5
#: s of such samples a window needs
MIN_SHOWN = 2.0
#: rad, the headings tried (5 deg apart)
HEADING_GRID = np.deg2rad(np.arange(-180.0, 180.0, 5.0))
#: rad, how far a window may move from its neighbour's heading, in steps of FOLLOW_STEP
FOLLOW_RANGE = np.deg2rad(30.0)
FOLLOW_STEP = np.deg2rad(2.0)
#: rad, how far the anchor's heading is refined from its grid heading (past the grid's step)
ANCHOR_RANGE = np.deg2rad(6.0)
#: rad per rad, the upper-arm skin's missed twists tried (the simulator's skin misses 0.43,
#: Cutti et al. 2005's 70 % followed)
SKIN_TWISTS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
#: rad, beyond which flexion is penalised: past the human elbow's range (about 140-150 deg
#: of active flexion, Soucie et al. 2011)
FLEXION_LIMIT = np.deg2rad(150.0)
#: below this clarity (its other valleys' cost over its best's) the anchor window's heading is
#: ambiguous: the path is anchored on it all the same, and marked so
CLARITY = 1.3
#: rad, the spread of the upper arm's long axis over a window (90th percentile of its angle
#: from their mean direction) from which an unclear window may anchor: the upper arm moves
#: (circles and rectangles 17-25 deg, the forearm rotation test 1-3 deg, realistic profile)
MIN_UPPER_SPREAD = np.deg2rad(10.0)
#: the least clarity that anchors the path at all (a clarity below 1 comes only from costs
#: under :data:`COST_FLOOR`: every heading keeps the constraint)
MIN_CLARITY = 1.0
#: rad, the least cost a clarity is taken over: an elbow constraint kept to within a
#: microradian everywhere (exact data, a heading the motion cannot show at all) has a
#: clarity near 0, below :data:`MIN_CLARITY`, so no such window anchors the path
COST_FLOOR = 1e-6
#: windows the anchor is looked for on at most (spread over the stretch)
ANCHOR_CANDIDATES = 20
#: an anchor's or a follower's refinement steps, rad
REFINE_STEPS = (np.deg2rad(0.5), np.deg2rad(0.1))

#: reads ``(upper_arm, forearm)`` ``world_from_sensor`` quaternions (M, 4) of rows
Reader = Callable[[slice], tuple[np.ndarray, np.ndarray]]


@dataclass
class RelativeHeading:
    """The forearm's heading error relative to the upper arm over one gap-free stretch.

    Attributes
    ----------
    centres : ndarray (W,)
        Rows (from the stretch's first) the headings belong to: the mean row of the samples
        of each window that showed it.
    headings : ndarray (W,)
        rad, the turn about the world vertical that brings the forearm sensor's
        ``world_from_sensor`` onto the upper arm's heading, at each centre (unwrapped).
    clarity : float
        How many times its best its anchor window's next valley costs (0 where no window
        showed the heading, inf where the anchor had one valley only).
    skin_twist : float
        rad per rad, the upper-arm skin's missed twist the anchor window fitted best.
    rows : int
        Rows of the stretch.
    """

    centres: np.ndarray
    headings: np.ndarray
    clarity: float
    skin_twist: float
    rows: int

    @property
    def anchored(self) -> bool:
        """Whether a window showed the heading, so that it was estimated."""
        return len(self.headings) > 0

    @property
    def ambiguous(self) -> bool:
        """Whether it was estimated from an anchor whose clarity is below :data:`CLARITY`
        (a heading and its mirror nearly tie)."""
        return self.anchored and self.clarity < CLARITY

    def angle(self, rows: slice | None = None) -> np.ndarray:
        """rad, (M,): the turn at each of ``rows`` (all rows by default): interpolated
        between :attr:`centres`, held beyond them; 0 where nothing was estimated."""
        rows = rows or slice(0, self.rows)
        index = np.arange(rows.start, rows.stop)
        if not self.anchored:
            return np.zeros(len(index))
        return np.interp(index, self.centres, self.headings)

    def summary(self) -> dict:
        """What a track sidecar says of it: whether it was estimated, and its range (deg)."""
        if not self.anchored:
            return {"estimated": False}
        clarity = round(float(self.clarity), 2) if np.isfinite(self.clarity) else None
        return {"estimated": True, "clarity": clarity,  # None: the anchor had one valley
                "ambiguous": bool(self.ambiguous),
                "first_deg": round(float(np.rad2deg(self.headings[0])), 2),
                "range_deg": round(float(np.rad2deg(np.ptp(self.headings))), 2)}


def ambiguity_message(headings: list[RelativeHeading], source: str) -> str | None:
    """The one-line warning for a recording whose forearm heading was anchored on an
    ambiguous window (None where none was)."""
    unclear = [found.clarity for found in headings if found.ambiguous]
    if not unclear:
        return None
    return (f"{source}: without a magnetometer the forearm's heading is ambiguous (the "
            f"elbow's constraint fits its next heading only {min(unclear):.2f} times worse, "
            f"under {CLARITY}); elbow flexion and forearm rotation may be off by tens of "
            "degrees")


def warn_if_ambiguous(headings: list[RelativeHeading], source: str) -> None:
    """Warn (:class:`~armtrack.core.errors.ArmtrackWarning`, :func:`ambiguity_message`,
    attributed to the tracker's caller) where a heading was anchored on an ambiguous
    window."""
    unclear = ambiguity_message(headings, source)
    if unclear:
        warnings.warn(unclear, ArmtrackWarning, stacklevel=3)


def turned_forearm(forearm_sensor: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """``world_from_sensor`` quaternions (N, 4) of the forearm turned by ``angle`` (rad,
    (N,)) about the world vertical."""
    return quat_multiply(calibration.heading_turn(angle), forearm_sensor)


def constraint_costs(upper_arm_sensor: np.ndarray, forearm_axis: np.ndarray,
                     headings: np.ndarray) -> np.ndarray:
    """The elbow constraint's RMS (G,) for each heading of the forearm.

    Parameters
    ----------
    upper_arm_sensor : ndarray (M, 4)
        ``world_from_sensor`` of the upper arm (turned by the skin's missed twist already).
    forearm_axis : ndarray (M, 3)
        The forearm sensor's x axis (along its bone) in its world frame.
    headings : ndarray (G,)
        rad, turns about the vertical to try.

    Returns
    -------
    ndarray (G,)
        RMS of ``j1 . x_fa`` (``j1`` the flexion axis from each heading's own flexion lean)
        with flexion past :data:`FLEXION_LIMIT` added (rad); inf where fewer than 5 samples
        flex enough to find the roll.
    """
    # (G, M, 3): the forearm axis turned by each heading, in the upper-arm sensor's frame
    turned = quat_rotate(calibration.heading_turn(headings)[:, None], forearm_axis[None])
    in_upper = quat_rotate(quat_conjugate(upper_arm_sensor)[None], turned)
    flexed = in_upper[..., 0] < np.cos(calibration.MIN_FLEXION_FOR_ROLL)
    lean = np.einsum("gm,gmk->gk", flexed.astype(float), in_upper[..., 1:])
    roll = np.arctan2(-lean[:, 1], lean[:, 0])
    flexion_axis = quat_rotate(axis_turn(-roll, 0), np.array([0.0, 0.0, 1.0]))
    dots = np.einsum("gmk,gk->gm", in_upper, flexion_axis)
    beyond = np.maximum(0.0, np.arccos(np.clip(in_upper[..., 0], -1.0, 1.0)) - FLEXION_LIMIT)
    costs = np.sqrt(np.mean(dots**2, axis=1) + np.mean(beyond**2, axis=1))
    return np.where(flexed.sum(axis=1) >= 5, costs, np.inf)


@dataclass
class _Window:
    """The samples of one window that show the heading."""

    centre: float  # the samples' mean row
    upper: np.ndarray  # (M, 4) the upper-arm sensor
    twist: np.ndarray  # (M,) its axial twist since the start
    forearm_axis: np.ndarray  # (M, 3)
    upper_spread: float  # rad, how far the upper arm's long axis moves (MIN_UPPER_SPREAD)

    def costs(self, headings: np.ndarray, twists=SKIN_TWISTS) -> np.ndarray:
        """(K, G): the constraint's cost for each skin twist and heading."""
        return np.stack([constraint_costs(self._turned(k), self.forearm_axis, headings)
                         for k in twists])

    def _turned(self, skin_twist: float) -> np.ndarray:
        """The upper arm turned about its long axis by the twist its skin missed."""
        if skin_twist == 0.0:
            return self.upper
        return quat_multiply(self.upper, axis_turn(skin_twist * self.twist, 0))

    def refined(self, around: float, span: float, twists=SKIN_TWISTS) -> tuple[float, float]:
        """The best heading within ``span`` of ``around`` (rad, refined to 0.1 deg) and its
        skin twist, of ``twists``."""
        headings = around + np.arange(-span, span + 1e-9, FOLLOW_STEP)
        table = self.costs(headings, twists)
        twist, best = np.unravel_index(int(np.argmin(table)), table.shape)
        heading, upper = headings[best], self._turned(twists[twist])
        for step in REFINE_STEPS:
            fine = heading + step * np.arange(-5, 6)
            heading = fine[int(np.argmin(constraint_costs(upper, self.forearm_axis, fine)))]
        return float(heading), float(twists[twist])


def _planned(n: int, fs: float, start: int) -> list[slice]:
    """The windows' rows over a stretch of ``n`` rows, after ``start`` rows of static
    start (one window where the stretch is shorter than one)."""
    length = int(round(WINDOW_DURATION * fs))
    step = int(round(WINDOW_STEP * fs))
    begins = list(range(start, max(start + 1, n - length + 1), step))
    if begins[-1] + length < n:
        begins.append(max(start, n - length))
    return [slice(begin, min(n, begin + length)) for begin in begins]


def _window(read: Reader, rows: slice, reference: np.ndarray, fs: float) -> _Window | None:
    """A window's samples that show the heading (None with fewer than :data:`MIN_SHOWN` s
    of them)."""
    upper, fore = read(rows)
    thin = max(1, (rows.stop - rows.start) // WINDOW_SAMPLES)
    upper, fore = upper[::thin], fore[::thin]
    ok = np.all(np.isfinite(upper), axis=1) & np.all(np.isfinite(fore), axis=1)
    axis = segment_axis(fore[ok])
    shown = np.hypot(axis[:, 0], axis[:, 1]) >= MIN_HORIZONTAL
    if shown.sum() * thin / fs < MIN_SHOWN:  # samples thinned: counted back in seconds
        return None
    upper = upper[ok][shown]
    # the heading is the shown samples': it belongs to their mean time, not the window's
    # middle (a window half in a pause, with the heading drifting)
    at = rows.start + thin * float(np.mean(np.flatnonzero(ok)[shown]))
    return _Window(at, upper, calibration.upper_arm_twist(upper, reference), axis[shown],
                   _spread(segment_axis(upper)))


def _spread(axes: np.ndarray) -> float:
    """rad, the 90th percentile of the angles of unit vectors (M, 3) from their mean
    direction."""
    mean = axes.mean(axis=0)
    mean /= max(float(np.linalg.norm(mean)), 1e-12)
    return float(np.percentile(np.arccos(np.clip(axes @ mean, -1.0, 1.0)), 90))


def _clarity(costs: np.ndarray) -> tuple[int, float]:
    """The best heading's index on :data:`HEADING_GRID` and how many times its cost the
    deepest other valley (local minimum of the circular profile, 20 deg or more away)
    costs."""
    best = int(np.argmin(costs))
    valleys = (costs < np.roll(costs, 1)) & (costs <= np.roll(costs, -1))
    apart = np.abs((HEADING_GRID - HEADING_GRID[best] + np.pi) % (2 * np.pi) - np.pi)
    others = costs[valleys & (apart > np.deg2rad(20.0))]
    if not len(others):
        return best, float("inf")
    return best, float(others.min() / max(costs[best], COST_FLOOR))


def _neighbours(twist: float) -> tuple:
    """The skin twists a follower tries: its neighbour's and the next ones on the grid."""
    k = SKIN_TWISTS.index(twist)
    return SKIN_TWISTS[max(0, k - 1):k + 2]


def estimate_relative_heading(read: Reader, n: int, fs: float, start: int
                              ) -> RelativeHeading:
    """The forearm's heading error over a gap-free stretch (module docstring).

    Parameters
    ----------
    read : callable
        ``read(rows) -> (upper_arm, forearm)``: the sensors' ``world_from_sensor``
        quaternions (M, 4) of ``rows`` (a slice of the stretch's rows), each on its own
        heading (6D orientation); a long recording reads them from its stores.
    n : int
        Rows in the stretch.
    fs : float
        Hz.
    start : int
        Rows of its static start (at least 1): the upper-arm twist's reference, and where
        the windows begin.

    Returns
    -------
    RelativeHeading
    """
    start = max(1, start)
    reference = read(slice(0, start))[0].mean(axis=0)
    reference /= np.linalg.norm(reference)
    plan = _planned(n, fs, start)
    # the anchor is looked for on at most ANCHOR_CANDIDATES windows spread over the stretch
    # (the whole grid costs 30 ms a window, a follower 1 ms); the rest follow neighbours
    candidates = np.unique(np.linspace(0, len(plan) - 1, min(len(plan), ANCHOR_CANDIDATES))
                           .round().astype(int))
    windows: dict[int, _Window | None] = {}
    anchor, clarity, grid_heading = None, 0.0, 0.0
    for k in candidates:
        windows[k] = _window(read, plan[k], reference, fs)
        if windows[k] is None:
            continue
        costs = windows[k].costs(HEADING_GRID).min(axis=0)
        if not np.isfinite(costs).any():
            continue
        best, clear = _clarity(costs)
        # an unclear window anchors only where the upper arm moves (module docstring)
        if clear < CLARITY and windows[k].upper_spread < MIN_UPPER_SPREAD:
            continue
        if clear > clarity:
            anchor, clarity, grid_heading = k, clear, HEADING_GRID[best]
    if anchor is None or clarity < MIN_CLARITY:
        return RelativeHeading(np.empty(0), np.empty(0), clarity, 0.0, n)
    # (heading, skin twist, centre row) by window
    found = {anchor: (*windows[anchor].refined(grid_heading, ANCHOR_RANGE),
                      windows[anchor].centre)}
    for order in (range(anchor + 1, len(plan)), range(anchor - 1, -1, -1)):
        last = found[anchor]
        for k in order:
            window = windows.pop(k) if k in windows else _window(read, plan[k], reference, fs)
            if window is None:
                continue
            found[k] = last = (*window.refined(last[0], FOLLOW_RANGE, _neighbours(last[1])),
                               window.centre)
    order = sorted(found)
    return RelativeHeading(np.array([found[k][2] for k in order]),
                           np.unwrap([found[k][0] for k in order]), clarity,
                           found[anchor][1], n)


def forearm_heading(upper_arm_sensor: np.ndarray, forearm_sensor: np.ndarray, fs: float,
                    start: int) -> RelativeHeading:
    """:func:`estimate_relative_heading` of a stretch held in memory:
    ``world_from_sensor`` quaternions (N, 4) of both sensors."""
    return estimate_relative_heading(
        lambda rows: (upper_arm_sensor[rows], forearm_sensor[rows]),
        len(upper_arm_sensor), fs, start)
