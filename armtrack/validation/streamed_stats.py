"""The paper's agreement statistics of series given block by block (a recording too long to
hold): sums for the means, spreads and correlations, and Wilcoxon's signed-rank test from
the differences alone, sorted in two halves.

They give what :mod:`armtrack.validation.stats` and :mod:`armtrack.validation.agreement`
give of the whole series, to rounding (tests/validation/test_long_validation.py).
"""

from __future__ import annotations

import numpy as np

#: values of one sorted half looked up at a time by :func:`wilcoxon_p`
LOOKUP_BLOCK = 1 << 18


class NanMean:
    """The NaN-ignoring mean of (M, C) rows, accumulated over blocks of them (what
    ``np.nanmean(rows, axis=0)`` gives of their concatenation, to rounding)."""

    def __init__(self, columns: int = 3):
        self.total, self.count = np.zeros(columns), np.zeros(columns)

    def add(self, rows: np.ndarray) -> None:
        seen = np.isfinite(rows)
        self.total += np.where(seen, rows, 0.0).sum(axis=0)
        self.count += seen.sum(axis=0)

    def mean(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.total / self.count


class PairSums:
    """Sums over the pairs of an estimate and its reference (scalar series, NaN pairs left
    out), about the first pair (which keeps their cancellation small)."""

    def __init__(self):
        self.n = 0
        self.origin = None
        self.sums = np.zeros(6)  # d, d^2, e, e^2, r, r^2 (about the origin)
        self.cross = 0.0  # e r
        self.lagged = np.zeros(2)  # e_i e_(i-1), r_i r_(i-1) over consecutive kept pairs
        self.first = self.last = None  # the first and last kept (e, r), about the origin
        self.low = np.full(2, np.inf)
        self.high = np.full(2, -np.inf)

    def add(self, estimate: np.ndarray, reference: np.ndarray) -> None:
        """The next pairs (M,) each, in order."""
        ok = np.isfinite(estimate) & np.isfinite(reference)
        if not ok.any():
            return
        e, r = estimate[ok], reference[ok]
        if self.origin is None:
            self.origin = (e[0], r[0])
        self.low = np.minimum(self.low, [e.min(), r.min()])
        self.high = np.maximum(self.high, [e.max(), r.max()])
        e, r = e - self.origin[0], r - self.origin[1]
        d = e - r
        self.sums += [d.sum(), d @ d, e.sum(), e @ e, r.sum(), r @ r]
        self.cross += e @ r
        if self.last is not None:
            self.lagged += [e[0] * self.last[0], r[0] * self.last[1]]
        self.lagged += [e[1:] @ e[:-1], r[1:] @ r[:-1]]
        if self.first is None:
            self.first = (e[0], r[0])
        self.last = (e[-1], r[-1])
        self.n += len(e)

    def _moments(self):
        n = self.n
        d_mean = self.sums[0] / n + (self.origin[0] - self.origin[1])
        centred_d = self.sums[1] - self.sums[0] ** 2 / n
        e_mean, r_mean = self.sums[2] / n, self.sums[4] / n
        e_var = self.sums[3] - n * e_mean**2
        r_var = self.sums[5] - n * r_mean**2
        covariance = self.cross - n * e_mean * r_mean
        return d_mean, centred_d, e_mean, r_mean, e_var, r_var, covariance

    def varies(self) -> bool:
        """Neither side constant."""
        return bool(np.all(self.high > self.low))

    def mean_sd_rms(self) -> tuple[float, float, float]:
        """Mean, S.D. (ddof 1) and RMS of the differences (NaN below 2 pairs)."""
        if self.n < 2:
            return np.nan, np.nan, np.nan
        d_mean, centred_d, *_ = self._moments()
        sd = np.sqrt(max(centred_d, 0.0) / (self.n - 1))
        # the mean square about zero from the one about the mean
        rms = np.sqrt(max(centred_d, 0.0) / self.n + d_mean**2)
        return float(d_mean), float(sd), float(rms)

    def pearson(self) -> float:
        """Pearson r of the pairs, NaN where either side is constant."""
        if self.n < 2 or not self.varies():
            return np.nan
        *_, e_var, r_var, covariance = self._moments()
        return float(np.clip(covariance / np.sqrt(e_var * r_var), -1.0, 1.0))

    def effective_correlation(self) -> tuple[float, float, float]:
        """:func:`armtrack.validation.agreement.effective_correlation` of the pairs."""
        from scipy import stats

        n = self.n
        if n < 4 or not self.varies():
            return np.nan, float(n), np.nan
        _, _, e_mean, r_mean, e_var, r_var, _ = self._moments()
        r = self.pearson()

        def lag1(k, mean, var):  # the kept sequence's lag-1 autocorrelation
            total = self.sums[2 * k + 2]
            after_first = total - self.first[k]
            before_last = total - self.last[k]
            numerator = self.lagged[k] - mean * (after_first + before_last) + (n - 1) * mean**2
            return numerator / var

        rho = lag1(0, e_mean, e_var) * lag1(1, r_mean, r_var)
        n_eff = float(np.clip(n * (1 - rho) / (1 + rho), 3.0, n))
        t = r * np.sqrt((n_eff - 2) / max(1 - r * r, 1e-12))
        return r, n_eff, float(2 * stats.t.sf(abs(t), n_eff - 2))


def wilcoxon_p(difference: np.ndarray) -> float:
    """Two-sided p of Wilcoxon's signed-rank test of differences (N,) finite, N > 50: the
    normal approximation ``scipy.stats.wilcoxon`` uses there (zeros dropped, average ranks
    for ties with their correction, no continuity correction), NaN where every difference
    is zero.

    The positive and the negative differences' sizes are sorted apart; each positive
    one's average rank is counted from both, :data:`LOOKUP_BLOCK` at a time, so the memory
    is the differences' once over, not scipy's ranks and their sorting.
    """
    from scipy import stats

    positive = difference[difference > 0]
    positive.sort()  # in place: the copies are the memory
    negative = difference[difference < 0]
    np.negative(negative, out=negative)
    negative.sort()
    count = float(len(positive) + len(negative))
    if count == 0:
        return np.nan
    rank_sum, ties = 0.0, 0.0
    for half in (positive, negative):
        for first in range(0, len(half), LOOKUP_BLOCK):
            values = half[first:first + LOOKUP_BLOCK]
            below = np.zeros(len(values))
            equal = np.zeros(len(values))
            for other in (positive, negative):
                left = np.searchsorted(other, values, "left")
                below += left
                equal += np.searchsorted(other, values, "right") - left
            if half is positive:  # each one's average rank
                rank_sum += float((below + (equal + 1) / 2).sum())
            ties += float((equal**2 - 1).sum())  # the sum over tie groups of t^3 - t
    mean = count * (count + 1) / 4
    se = np.sqrt((count * (count + 1) * (2 * count + 1) - ties / 2) / 24)
    if se == 0:
        return np.nan
    z = (rank_sum - mean) / se
    return float(2 * stats.norm.sf(abs(z)))
