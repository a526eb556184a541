"""Repetitions of a movement: the cycles a periodic task is cut into.

A cycle runs from one trough of a signal to the next: the wrist path along its main
direction (or along its first two directions over its working part, for repetitions about
a posture away from the start, as in reaching), or an elbow angle where the wrist barely
moves (forearm rotation).  The same rule cuts an optical reference's repetitions for
validation (:mod:`armtrack.validation.validate`) and a tracked arm's for its per-repetition
range of motion (:mod:`armtrack.tracking.repetitions`), so that the two systems' cycles
mean the same thing.
"""

from __future__ import annotations

import numpy as np


def segment_cycles(signal: np.ndarray, fs: float, *, min_period: float = 0.8,
                   prominence: float = 0.3) -> list[slice]:
    """Cycles of a periodic movement: from one trough of ``signal`` (N,) to the next.

    Troughs must be ``prominence`` x the signal's range deep and ``min_period`` s apart.
    Returns an empty list when fewer than two troughs are found.
    """
    from scipy.signal import find_peaks

    x = np.array(signal, dtype=float)  # a copy, negated in place below
    ok = np.isfinite(x)
    if ok.sum() < 3:
        return []
    if not ok.all():  # gaps filled linearly (held beyond the ends)
        x[~ok] = np.interp(np.flatnonzero(~ok), np.flatnonzero(ok), x[ok])
    del ok
    span = np.ptp(x)
    if span == 0:
        return []
    np.negative(x, out=x)  # the troughs as peaks
    troughs, _ = find_peaks(x, prominence=prominence * span,
                            distance=max(1, int(min_period * fs)))
    return [slice(int(a), int(b)) for a, b in zip(troughs[:-1], troughs[1:], strict=True)]


def principal_signal(path: np.ndarray, component: int = 0) -> np.ndarray:
    """Projection of a (N, 3) path on its principal direction number ``component`` (N,)
    (0: the direction of largest variance), the direction signed by :func:`signed_direction`."""
    ok = np.all(np.isfinite(path), axis=1)
    if ok.sum() < 3:  # no direction to speak of
        return np.full(len(path), np.nan)
    centred = path - np.nanmean(path, axis=0)
    _, _, vt = np.linalg.svd(centred[ok], full_matrices=False)
    return centred @ signed_direction(vt[component])


def signed_direction(direction: np.ndarray) -> np.ndarray:
    """A principal direction (3,) with its largest component positive: an SVD or an
    eigen-decomposition may give either sign, and the cycles are cut at the signal's troughs."""
    return direction if direction[np.argmax(np.abs(direction))] >= 0 else -direction


def active_span(path: np.ndarray, start: int) -> slice | None:
    """The working part of a (N, 3) path: from the first to the last sample farther from
    the start position (mean of the first ``start`` samples) than half the largest such
    distance.  It leaves out the still start and end and half of the moves into and out
    of a working posture away from the start (reaching), which otherwise dominate the
    path's main direction and range.  None when the path is too short or never moves."""
    path = np.asarray(path, dtype=float)
    head = path[:max(1, start)]
    head = head[np.all(np.isfinite(head), axis=1)]
    if not len(head):
        return None
    distance = np.linalg.norm(path - head.mean(axis=0), axis=1)
    if not np.isfinite(distance).any() or np.nanmax(distance) == 0:
        return None
    far = np.flatnonzero(distance > 0.5 * np.nanmax(distance))
    return slice(int(far[0]), int(far[-1]) + 1) if len(far) >= 3 else None


def regular_cycles(cycles: list[slice], tolerance: float = 0.25) -> bool:
    """Whether at least two cycles were found and their durations vary by at most
    ``tolerance`` (coefficient of variation): repetitions, not troughs of noise."""
    if len(cycles) < 2:
        return False
    durations = np.array([c.stop - c.start for c in cycles], dtype=float)
    return bool(durations.std() <= tolerance * durations.mean())


#: the angles that may cut the cycles where the wrist barely moves, in order of preference
CYCLE_ANGLES = ("forearm_rotation", "elbow_flexion")
#: range (deg) an angle must span to drive the cycles
CYCLE_ANGLE_RANGE = 30.0
#: range (m) a wrist signal must span to drive the cycles
CYCLE_POSITION_RANGE = 0.02
#: a cycle ends where it began: the wrist's gap between its start and its end at most this
#: fraction of the farthest it travels from its start in between (median over the cycles)
MAX_RETURN_GAP = 0.5


def movement_cycles(wrist: np.ndarray, angles: dict, fs: float,
                    start: int) -> tuple[str | None, list]:
    """The repetitions of a movement and the signal that cut them.

    Candidates: the wrist path along its main direction; along its first two directions
    over its working part (:func:`active_span`: repetitions around a posture away
    from the start, as in reaching); the forearm rotation and elbow flexion angles
    (rotation tests, where the wrist barely moves).  Each must span a real range
    (:data:`CYCLE_POSITION_RANGE`, :data:`CYCLE_ANGLE_RANGE`) and cut regular cycles
    that end where they began (:func:`returns_to_start`); the one with the most cycles
    wins, the first listed on ties (:func:`choose_cycles`).

    Parameters
    ----------
    wrist : ndarray (N, 3)
        The wrist path, m, in any fixed frame (NaN in gaps).
    angles : dict of str to ndarray (N,)
        ``"forearm_rotation"`` and ``"elbow_flexion"``, deg, where available.
    fs : float
        Sampling rate, Hz.
    start : int
        Samples of the still start (the working part is what lies away from it).

    Returns
    -------
    signal : str or None
        What cut the cycles (``"wrist"``, ``"wrist, working part, direction 1"``, an
        angle's name); None where nothing cut regular cycles.
    cycles : list of slice
        Each cycle's samples, in order; empty where none were found.
    """
    def candidates():
        yield "wrist", principal_signal(wrist), CYCLE_POSITION_RANGE
        span = active_span(wrist, start)
        if span is not None:
            for component in (0, 1):
                signal = np.full(len(wrist), np.nan)
                signal[span] = principal_signal(wrist[span], component)
                yield (f"wrist, working part, direction {component + 1}", signal,
                       CYCLE_POSITION_RANGE)
        for key in CYCLE_ANGLES:
            if key in angles:
                yield key, angles[key], CYCLE_ANGLE_RANGE

    return choose_cycles(candidates(), fs, lambda cycles: returns_to_start(wrist, cycles))


def choose_cycles(candidates, fs: float, returns=None) -> tuple[str | None, list]:
    """The candidate cutting the most regular cycles (the first on ties): ``candidates``
    gives ``(name, signal (N,), range needed)`` in order of preference, one at a time;
    ``returns`` (cycles -> bool), if given, must also hold of a candidate's cycles
    (:func:`returns_to_start`: each ends where it began)."""
    best_name, best = None, []
    for name, signal, needed in candidates:
        if np.isfinite(signal).sum() < 3 or np.nanmax(signal) - np.nanmin(signal) < needed:
            continue
        cycles = segment_cycles(signal, fs)
        if (regular_cycles(cycles) and len(cycles) > len(best)
                and (returns is None or returns(cycles))):
            best_name, best = name, cycles
    return best_name, best


def cycle_boundaries(cycles: list[slice], n: int) -> np.ndarray:
    """int (k + 1,): each cycle's first sample and the last one's end (the next trough,
    its last sample where that lies beyond a recording of ``n`` samples)."""
    return np.minimum(np.array([c.start for c in cycles] + [cycles[-1].stop]), n - 1)


def returned(boundary_points: np.ndarray, excursions: np.ndarray,
             max_gap: float = MAX_RETURN_GAP) -> bool:
    """Whether cycles end where they began: the median, over the cycles whose wrist travels
    :data:`CYCLE_POSITION_RANGE` or more from its start, of the gap between its start and
    its end over that excursion is at most ``max_gap``; True where no cycle travels so far
    (a rotation test: the wrist stays put, and the cycles are the forearm's).

    Parameters
    ----------
    boundary_points : ndarray (k + 1, 3)
        The wrist at each cycle's start and at the last one's end, m (NaN where unknown).
    excursions : ndarray (k,)
        m, the farthest the wrist gets from each cycle's start within the cycle.
    """
    gaps = np.linalg.norm(np.diff(boundary_points, axis=0), axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        judged = np.isfinite(gaps) & (excursions >= CYCLE_POSITION_RANGE)
    if not judged.any():
        return True
    return bool(np.median(gaps[judged] / excursions[judged]) <= max_gap)


def returns_to_start(wrist: np.ndarray, cycles: list[slice],
                     max_gap: float = MAX_RETURN_GAP) -> bool:
    """:func:`returned` of ``cycles`` of the wrist path (N, 3), m (NaN in gaps).

    A trough of the wrist's second direction of movement may lie at both ends of a swing
    (an elbow curl past 90 deg: the wrist's arc bulges beyond its ends), which cuts each
    repetition in two, the second half starting where the first began its way back; a
    repetition ends where it began."""
    wrist = np.asarray(wrist, dtype=float)
    excursions = np.array([np.nanmax(np.linalg.norm(wrist[c] - wrist[c.start], axis=1),
                                     initial=0.0) for c in cycles])
    return returned(wrist[cycle_boundaries(cycles, len(wrist))], excursions, max_gap)
