"""Agreement statistics between a tracked quantity and its reference, as the paper reports.

Per axis: mean error, S.D. of the error, RMS error, Pearson r between the two series,
Wilcoxon signed-rank p (``scipy.stats.wilcoxon``; p > 0.05 = no significant difference);
then the mean over x, y, z, as Tables 1-5 of Zhou et al. (2008) give them.  Periodic
movements are cut into cycles and analysed cycle by cycle.  Bland-Altman bias and 95 %
limits of agreement complete the picture.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

STAT_COLUMNS = ["Mean", "S.D.", "RMS", "Correlation", "p-Value"]
#: S.D.s either side of the bias within which 95 % of normally distributed differences
#: fall: the limits of agreement (Bland & Altman 1986, who round it so)
LIMITS_SPREAD = 1.96


def limits_of_agreement(bias, sd):
    """The 95 % limits of agreement ``(lower, upper)`` about ``bias`` for differences of
    standard deviation ``sd`` (scalars or arrays of one shape, the differences' units)."""
    return bias - LIMITS_SPREAD * sd, bias + LIMITS_SPREAD * sd


def _pairs(estimate, reference):
    est = np.asarray(estimate, dtype=float)
    ref = np.asarray(reference, dtype=float)
    if est.ndim == 1:
        est, ref = est[:, None], ref[:, None]
    ok = np.all(np.isfinite(est), axis=1) & np.all(np.isfinite(ref), axis=1)
    return est[ok], ref[ok]


def axis_agreement(estimate: np.ndarray, reference: np.ndarray) -> pd.DataFrame:
    """Statistics per axis (rows) for (N, D) or (N,) series; NaN rows dropped.

    Columns :data:`STAT_COLUMNS`; ``n`` the number of pairs.
    """
    est, ref = _pairs(estimate, reference)
    n = len(est)
    values = np.full((len(STAT_COLUMNS), est.shape[1]), np.nan)
    if n >= 2:
        values = _axis_statistics(est[None], ref[None])[0]
    table = pd.DataFrame(values.T, columns=STAT_COLUMNS)
    table.insert(0, "n", n)
    return table


def agreement(estimate: np.ndarray, reference: np.ndarray) -> dict[str, float]:
    """The paper's row: :func:`axis_agreement` averaged over the axes."""
    table = axis_agreement(estimate, reference)
    out = {c: float(table[c].mean()) for c in STAT_COLUMNS}
    out["n"] = int(table["n"].min()) if len(table) else 0
    return out


def bland_altman(estimate: np.ndarray, reference: np.ndarray) -> pd.DataFrame:
    """Bias and 95 % limits of agreement (:func:`limits_of_agreement`) per axis."""
    est, ref = _pairs(estimate, reference)
    diff = est - ref
    bias = diff.mean(axis=0)
    sd = diff.std(axis=0, ddof=1)
    lower, upper = limits_of_agreement(bias, sd)
    return pd.DataFrame({"bias": bias, "lower": lower, "upper": upper, "sd": sd})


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


def cycle_agreement(estimate: np.ndarray, reference: np.ndarray,
                    cycles: list[slice]) -> pd.DataFrame:
    """:func:`agreement` per cycle (one row per cycle, with its start and stop index).

    The cycles with the same number of valid pairs are computed together, each statistic
    once over all of them (an hour of reaching has a thousand cycles): the same numbers as
    :func:`agreement` of each cycle alone, to rounding.  Wilcoxon's test is computed as
    ``scipy.stats.wilcoxon`` computes it for each cycle alone: batched where that call
    would choose the same method for every cycle of the batch (the normal approximation
    above 50 pairs; the exact distribution at 50 or fewer without zero or tied
    differences), cycle by cycle otherwise.
    """
    est, ref = (np.asarray(x, dtype=float) for x in (estimate, reference))
    if est.ndim == 1:
        est, ref = est[:, None], ref[:, None]
    ok = np.all(np.isfinite(est), axis=1) & np.all(np.isfinite(ref), axis=1)
    rows = [np.flatnonzero(ok[cycle]) + (cycle.start or 0) for cycle in cycles]
    table = np.full((len(cycles), len(STAT_COLUMNS)), np.nan)
    counts = np.array([len(r) for r in rows], dtype=int)
    for n in np.unique(counts[counts >= 2]):
        members = np.flatnonzero(counts == n)
        index = np.stack([rows[k] for k in members])  # (G, n)
        table[members] = _batch_agreement(est[index], ref[index])
    frame = pd.DataFrame(table, columns=STAT_COLUMNS)
    frame["n"] = counts
    frame["cycle"] = np.arange(1, len(cycles) + 1)
    frame["start"] = [c.start for c in cycles]
    frame["stop"] = [c.stop for c in cycles]
    return frame


def _batch_agreement(est: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """:data:`STAT_COLUMNS` averaged over the axes (G, 5), for G series of n >= 2 pairs,
    ``est`` and ``ref`` (G, n, D) without NaN."""
    import warnings

    with warnings.catch_warnings():  # an axis of NaN only: NaN, as pandas' mean gives
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(_axis_statistics(est, ref), axis=2)


def _axis_statistics(est: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """:data:`STAT_COLUMNS` per series and axis (G, 5, D) of G series of n >= 2 pairs,
    ``est`` and ``ref`` (G, n, D) without NaN: mean, S.D. (ddof 1) and RMS of the
    differences, Pearson r where neither side is constant, Wilcoxon p where they differ."""
    import warnings

    from scipy import stats

    # each series' samples contiguous and last (G, D, n): numpy sums them pairwise, as it
    # sums a series alone
    est, ref = (np.ascontiguousarray(np.moveaxis(x, 1, -1)) for x in (est, ref))
    diff = est - ref
    per_axis = np.full((diff.shape[0], len(STAT_COLUMNS), diff.shape[1]), np.nan)
    per_axis[:, 0] = diff.mean(axis=-1)
    per_axis[:, 1] = diff.std(axis=-1, ddof=1)
    per_axis[:, 2] = np.sqrt(np.mean(diff**2, axis=-1))
    varies = (np.std(est, axis=-1) > 0) & (np.std(ref, axis=-1) > 0)
    if varies.any():
        with warnings.catch_warnings():  # constant series: masked out below
            warnings.simplefilter("ignore")
            r = stats.pearsonr(est, ref, axis=-1).statistic
        per_axis[:, 3] = np.where(varies, r, np.nan)
    per_axis[:, 4] = _wilcoxon_p(est, ref, np.any(diff != 0, axis=-1))
    return per_axis


def _wilcoxon_p(est: np.ndarray, ref: np.ndarray, differs: np.ndarray) -> np.ndarray:
    """Wilcoxon signed-rank p (G, D) of each series (G, D, n), NaN where ``differs`` is
    False; each as ``scipy.stats.wilcoxon(e, r)`` of that series alone gives it."""
    from scipy import stats

    n = est.shape[-1]
    p = np.full(differs.shape, np.nan)
    if not differs.any():
        return p
    e, r = est[differs], ref[differs]  # (S, n)
    if n > 50:  # scipy's "auto": the normal approximation, whatever the data
        p[differs] = stats.wilcoxon(e, r, axis=1).pvalue
        return p
    size = np.abs(e - r)
    # "auto" at 50 or fewer: exact without zero or tied differences, else other methods
    plain = np.all(size > 0, axis=1) & np.all(np.diff(np.sort(size, axis=1), axis=1) > 0,
                                              axis=1)
    values = np.empty(len(e))
    if plain.any():
        values[plain] = stats.wilcoxon(e[plain], r[plain], axis=1, method="exact").pvalue
    for k in np.flatnonzero(~plain):
        values[k] = stats.wilcoxon(e[k], r[k]).pvalue
    p[differs] = values
    return p
