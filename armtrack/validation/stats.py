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
