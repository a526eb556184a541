"""Agreement statistics that hold for repeated, autocorrelated measures.

A 20-s test at 25 Hz gives some 500 samples, but they are strongly autocorrelated: tests
that treat them as independent (the paper's per-sample Wilcoxon and Pearson) call tiny
differences significant.  Here the unit of analysis is the movement cycle (or, without
cycles, a fixed window):

- bias: the mean of the cycle means, with a t confidence interval over the cycles;
- p: the primary test is a t-test of the cycle means with their variance inflated by their
  own lag-1 autocorrelation (neighbouring cycles share an error's slow part) and the
  effective number of cycles as its degrees of freedom; Wilcoxon signed-rank over the cycle
  means is reported beside it (``scipy.stats.wilcoxon``; with fewer than 6 cycles it cannot
  reach 0.05);
- 95 % limits of agreement for repeated measures with a true value that varies (Bland &
  Altman 2007, "Agreement between methods of measurement with multiple observations per
  individual", J Biopharm Stat 17:571-582): the variance of the differences is the
  between-cycle component of a one-way analysis of variance plus the within-cycle one;
  their 95 % confidence intervals come from a bootstrap over the cycles;
- Lin's concordance correlation coefficient (Lin 1989) and ICC(A,1), two-way random
  effects, absolute agreement, single measurement (McGraw & Wong 1996), of the cycle means;
- Pearson r of the samples with an effective sample size for autocorrelation
  (``n (1 - r1x r1y) / (1 + r1x r1y)`` with the lag-1 autocorrelations; Bretherton et al.
  1999);
- the study-level bias: a linear mixed model with the subject as a random effect
  (``statsmodels`` MixedLM) over the subjects' cycle means.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import pandas as pd

from armtrack.validation.stats import limits_of_agreement

#: columns of ``agreement.tsv``
AGREEMENT_COLUMNS = ["test", "location", "quantity", "n_cycles", "bias", "bias_ci_low",
                     "bias_ci_high", "loa_low", "loa_high", "loa_low_ci_low", "loa_low_ci_high",
                     "loa_high_ci_low", "loa_high_ci_high", "ccc", "icc",
                     "p_wilcoxon_cycles", "p_t_cycles", "r", "n_effective", "p_r_effective"]
#: window length, s, where a test has no cycles
WINDOW = 2.0
BOOTSTRAP = 500


def windows(n: int, fs: float, length: float = WINDOW) -> list[slice]:
    """Consecutive windows of ``length`` s over ``n`` samples (the last partial one dropped)."""
    size = max(2, int(round(length * fs)))
    return [slice(k, k + size) for k in range(0, n - size + 1, size)]


def _groups(difference: np.ndarray, cycles: list[slice]) -> list[np.ndarray]:
    out = []
    for cycle in cycles:
        part = difference[cycle]
        part = part[np.isfinite(part)]
        if len(part):
            out.append(part)
    return out


def group_sums(groups: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the limits need of each group (cycle) of differences: its size, its sum and
    its sum of squares about its own mean, (k,) each."""
    sizes = np.array([len(g) for g in groups], dtype=float)
    sums = np.array([g.sum() for g in groups])
    squares = np.array([((g - g.mean()) ** 2).sum() for g in groups])
    return sizes, sums, squares


def limits_from_sums(sizes: np.ndarray, sums: np.ndarray, squares: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bias and 95 % limits of agreement from :func:`group_sums` (Bland & Altman 2007,
    section 5), along the last axis: (..., k) in, ``(bias, low, high)`` of shape (...) out
    (a bootstrap passes its resampled groups as rows)."""
    k = sizes.shape[-1]
    n = sizes.sum(axis=-1)
    grand = sums.sum(axis=-1) / n
    within = squares.sum(axis=-1) / np.maximum(n - k, 1)
    between = (sizes * (sums / sizes - grand[..., None]) ** 2).sum(axis=-1) / max(k - 1, 1)
    divisor = (n**2 - (sizes**2).sum(axis=-1)) / ((k - 1) * n) if k > 1 else 1.0
    sd = np.sqrt(np.maximum((between - within) / divisor, 0.0) + within)
    return (grand, *limits_of_agreement(grand, sd))


def repeated_limits(groups: list[np.ndarray]) -> tuple[float, float, float]:
    """Bias and 95 % limits of agreement of differences observed in groups (cycles), the
    true value varying (Bland & Altman 2007, section 5): ``(bias, low, high)``."""
    return tuple(float(v) for v in limits_from_sums(*group_sums(groups)))


def concordance(x: np.ndarray, y: np.ndarray) -> float:
    """Lin's concordance correlation coefficient of paired values (population moments)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    sxy = np.mean((x - x.mean()) * (y - y.mean()))
    denominator = x.var() + y.var() + (x.mean() - y.mean()) ** 2
    return float(2 * sxy / denominator) if denominator > 0 else np.nan


def icc_a1(x: np.ndarray, y: np.ndarray) -> float:
    """ICC(A,1) of two raters on the same targets (McGraw & Wong 1996, case 2A)."""
    data = np.column_stack([x, y]).astype(float)
    n, k = data.shape
    if n < 2:
        return np.nan
    grand = data.mean()
    rows = data.mean(axis=1)
    columns = data.mean(axis=0)
    msr = k * ((rows - grand) ** 2).sum() / (n - 1)
    msc = n * ((columns - grand) ** 2).sum() / (k - 1)
    sse = ((data - rows[:, None] - columns[None, :] + grand) ** 2).sum()
    mse = sse / ((n - 1) * (k - 1))
    denominator = msr + (k - 1) * mse + k / n * (msc - mse)
    return float((msr - mse) / denominator) if denominator > 0 else np.nan


def effective_correlation(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Pearson r of two autocorrelated series, the effective number of independent pairs,
    and the two-sided p of r against that number: ``(r, n_effective, p)``."""
    from scipy import stats

    ok = np.isfinite(x) & np.isfinite(y)
    x, y = np.asarray(x, dtype=float)[ok], np.asarray(y, dtype=float)[ok]
    n = len(x)
    if n < 4 or np.std(x) == 0 or np.std(y) == 0:
        return np.nan, float(n), np.nan

    def lag1(v):
        v = v - v.mean()
        return float(np.dot(v[1:], v[:-1]) / np.dot(v, v))

    r = float(np.corrcoef(x, y)[0, 1])
    rho = lag1(x) * lag1(y)
    n_eff = float(np.clip(n * (1 - rho) / (1 + rho), 3.0, n))
    t = r * np.sqrt((n_eff - 2) / max(1 - r * r, 1e-12))
    return r, n_eff, float(2 * stats.t.sf(abs(t), n_eff - 2))


def _standard_error(means: np.ndarray) -> tuple[float, float]:
    """Standard error of the mean of cycle means and their effective count: neighbouring
    cycles share an error's slow part, so the variance is inflated by the means' own lag-1
    autocorrelation (taken as 0 when negative, at most 0.9)."""
    n = len(means)
    centred = means - means.mean()
    r1 = float(np.dot(centred[1:], centred[:-1]) / np.dot(centred, centred)) if n > 2 and \
        np.any(centred) else 0.0
    r1 = min(max(r1, 0.0), 0.9)
    n_eff = max(2.0, n * (1 - r1) / (1 + r1))
    return float(means.std(ddof=1) * np.sqrt((1 + r1) / (1 - r1) / n)), n_eff


def cycle_tests(difference: np.ndarray, cycles: list[slice]) -> tuple[float, float]:
    """Two-sided p of a zero bias from the cycle means of ``difference`` (N,): the t-test
    (primary) and the Wilcoxon signed-rank test; NaN with fewer than 2 cycles."""
    means = np.array([g.mean() for g in _groups(np.asarray(difference, dtype=float), cycles)])
    return _mean_tests(means)


def _mean_tests(means: np.ndarray) -> tuple[float, float]:
    """:func:`cycle_tests` of the cycle means (k,)."""
    from scipy import stats

    if len(means) < 2:
        return np.nan, np.nan
    p_w = float(stats.wilcoxon(means).pvalue) if np.any(means != 0) else 1.0
    se, n_eff = _standard_error(means)
    if se == 0:
        return (1.0 if means.mean() == 0 else 0.0), p_w
    t_value = means.mean() / se
    return float(2 * stats.t.sf(abs(t_value), n_eff - 1)), p_w


@dataclass
class UnitSummary:
    """What the agreement of one quantity takes of each unit (cycle or window).

    Attributes
    ----------
    sizes, sums, squares, means : ndarray (k,)
        Of each unit with a finite difference (k of them): their count, sum, sum of squares
        about their mean, and their mean (``difference[unit]`` without NaN).
    estimate_means, reference_means : ndarray (K,)
        Of every unit: the NaN-ignoring mean of each side (NaN where it has none).
    """

    sizes: np.ndarray
    sums: np.ndarray
    squares: np.ndarray
    means: np.ndarray
    estimate_means: np.ndarray
    reference_means: np.ndarray

    @classmethod
    def join(cls, parts: list[UnitSummary]) -> UnitSummary:
        """The summary of consecutive units summarised in parts."""
        return cls(*(np.concatenate([getattr(p, f.name) for p in parts]) if parts else
                     np.zeros(0) for f in fields(cls)))


#: resampled cycles drawn at a time by the bootstrap (its memory, however many cycles)
BOOTSTRAP_BLOCK = 1 << 18


def _bootstrap_limits(sums: tuple, seed: int) -> np.ndarray:
    """Bias and limits (BOOTSTRAP, 3) of :data:`BOOTSTRAP` resamples of the cycles (their
    :func:`group_sums`): the resamples drawn as one ``(BOOTSTRAP, k)`` draw, in blocks of
    rows (the same numbers: a generator fills rows in turn)."""
    k = len(sums[0])
    rng = np.random.default_rng(seed)
    step = max(1, BOOTSTRAP_BLOCK // k)
    draws = []
    for first in range(0, BOOTSTRAP, step):
        picks = rng.integers(0, k, (min(step, BOOTSTRAP - first), k))
        draws.append(np.column_stack(limits_from_sums(*(part[picks] for part in sums))))
    return np.vstack(draws)


def unit_summaries(estimate: np.ndarray, reference: np.ndarray, units: list[slice]
                   ) -> UnitSummary:
    """:class:`UnitSummary` of a quantity (N,) each side over ``units``."""
    import warnings

    groups = _groups(np.asarray(estimate, dtype=float) - np.asarray(reference, dtype=float),
                     units)
    sizes, sums, squares = group_sums(groups)
    with warnings.catch_warnings():  # a unit with no sample of one side: NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        est_means = np.array([np.nanmean(estimate[c]) for c in units])
        ref_means = np.array([np.nanmean(reference[c]) for c in units])
    return UnitSummary(sizes, sums, squares, np.array([g.mean() for g in groups]),
                       est_means, ref_means)


def quantity_agreement(estimate: np.ndarray, reference: np.ndarray, cycles: list[slice],
                       *, seed: int = 0) -> dict:
    """The agreement of one scalar quantity (N,) over its cycles (see the module docstring)."""
    estimate, reference = np.asarray(estimate, dtype=float), np.asarray(reference, dtype=float)
    return agreement_from(unit_summaries(estimate, reference, cycles),
                          effective_correlation(estimate, reference), seed=seed)


def agreement_from(summary: UnitSummary, correlation: tuple[float, float, float], *,
                   seed: int = 0) -> dict:
    """:func:`quantity_agreement` from the units' summary and
    :func:`effective_correlation`'s ``(r, n_effective, p)``."""
    from scipy import stats

    out = {"n_cycles": len(summary.sizes)}
    r, n_eff, p_r = correlation
    out.update({"r": r, "n_effective": n_eff, "p_r_effective": p_r})
    if len(summary.sizes) < 2:
        return out | {k: np.nan for k in AGREEMENT_COLUMNS[4:17]}
    sums = (summary.sizes, summary.sums, summary.squares)
    means = sums[1] / sums[0]
    bias, low, high = (float(v) for v in limits_from_sums(*sums))
    se, n_eff = _standard_error(means)
    half = stats.t.ppf(0.975, n_eff - 1) * se
    draws = _bootstrap_limits(sums, seed)
    est_means, ref_means = summary.estimate_means, summary.reference_means
    ok = np.isfinite(est_means) & np.isfinite(ref_means)
    out.update({
        "bias": bias, "bias_ci_low": bias - half, "bias_ci_high": bias + half,
        "loa_low": low, "loa_high": high,
        "loa_low_ci_low": float(np.percentile(draws[:, 1], 2.5)),
        "loa_low_ci_high": float(np.percentile(draws[:, 1], 97.5)),
        "loa_high_ci_low": float(np.percentile(draws[:, 2], 2.5)),
        "loa_high_ci_high": float(np.percentile(draws[:, 2], 97.5)),
        "ccc": concordance(est_means[ok], ref_means[ok]),
        "icc": icc_a1(est_means[ok], ref_means[ok]),
    })
    out["p_t_cycles"], out["p_wilcoxon_cycles"] = _mean_tests(summary.means)
    return out


def analysis_units(n: int, cycles: list[slice], fs: float) -> list[slice]:
    """The cycles, or :data:`WINDOW`-s windows of the ``n`` samples where there are none."""
    return cycles if cycles else windows(n, fs)


def _scalar_series(tracked: dict, reference: dict, cycles: list[slice], fs: float):
    """``(location, quantity, estimate (N,), reference (N,))`` for every joint axis and
    angle both dicts hold, and the cycles to use (:data:`WINDOW`-s windows without)."""
    n = len(next(iter(tracked.values())))
    units = analysis_units(n, cycles, fs)
    series = []
    for key in tracked:
        if key not in reference:
            continue
        est, ref = np.asarray(tracked[key]), np.asarray(reference[key])
        if est.ndim == 2:
            series += [(key, axis, est[:, k], ref[:, k]) for k, axis in enumerate("xyz")]
        else:
            series.append((key, "angle", est, ref))
    return series, units


def agreement_row(test: str, location: str, quantity: str, estimate: np.ndarray,
                  reference: np.ndarray, units: list[slice]) -> dict:
    """One row of ``agreement.tsv``: a joint axis (m) or an angle (deg), (N,) each."""
    return {"test": test, "location": location, "quantity": quantity,
            **quantity_agreement(estimate, reference, units)}


def agreement_table(test: str, tracked: dict, reference: dict, cycles: list[slice],
                    fs: float) -> pd.DataFrame:
    """``agreement.tsv``: one row per joint axis (positions, m) and per angle (deg).

    ``tracked`` and ``reference`` map joints to (N, 3) and angles to (N,); without cycles
    the statistics use :data:`WINDOW`-s windows.
    """
    series, units = _scalar_series(tracked, reference, cycles, fs)
    rows = [agreement_row(test, location, quantity, e, r, units)
            for location, quantity, e, r in series]
    return pd.DataFrame(rows, columns=AGREEMENT_COLUMNS)


def study_bias(values: pd.DataFrame) -> dict:
    """Study-level bias with a 95 % CI from a linear mixed model, subject as a random
    effect (``statsmodels`` MixedLM, REML): ``values`` has columns ``subject`` and
    ``difference`` (e.g. every subject's cycle means)."""
    import statsmodels.formula.api as smf

    data = values.dropna(subset=["difference"])
    if data.subject.nunique() < 2:
        mean = float(data.difference.mean())
        return {"bias": mean, "ci_low": np.nan, "ci_high": np.nan,
                "subjects": int(data.subject.nunique())}
    fit = smf.mixedlm("difference ~ 1", data, groups=data["subject"]).fit(reml=True)
    low, high = fit.conf_int().loc["Intercept"]
    return {"bias": float(fit.params["Intercept"]), "ci_low": float(low),
            "ci_high": float(high), "subjects": int(data.subject.nunique())}


def cycle_differences(test: str, tracked: dict, reference: dict, cycles: list[slice],
                      fs: float) -> pd.DataFrame:
    """The mean difference of every cycle (or window) per joint axis and angle: columns
    :data:`CYCLE_DIFFERENCE_COLUMNS` (m or deg); what a study-level analysis pools over
    subjects."""
    series, units = _scalar_series(tracked, reference, cycles, fs)
    rows = [row for location, quantity, e, r in series
            for row in cycle_difference_rows(test, location, quantity, e, r, units)]
    return pd.DataFrame(rows, columns=CYCLE_DIFFERENCE_COLUMNS)


#: columns of ``cycle_differences.tsv``
CYCLE_DIFFERENCE_COLUMNS = ["test", "location", "quantity", "cycle", "difference"]


def cycle_difference_rows(test: str, location: str, quantity: str, estimate: np.ndarray,
                          reference: np.ndarray, units: list[slice]) -> list[dict]:
    """The rows of ``cycle_differences.tsv`` of one joint axis or angle, (N,) each."""
    return difference_rows(test, location, quantity,
                           np.array([g.mean() for g in _groups(estimate - reference, units)]))


def difference_rows(test: str, location: str, quantity: str, means: np.ndarray) -> list[dict]:
    """The rows of ``cycle_differences.tsv`` from the units' mean differences (k,)."""
    return [{"test": test, "location": location, "quantity": quantity, "cycle": k + 1,
             "difference": float(mean)} for k, mean in enumerate(means)]


#: columns of the study-level agreement table
STUDY_COLUMNS = ["test", "location", "quantity", "subjects", "cycles", "bias", "bias_ci_low",
                 "bias_ci_high", "loa_low", "loa_high", "p_wilcoxon_subjects"]


def study_agreement(cycles: pd.DataFrame) -> pd.DataFrame:
    """Subject-level agreement from every subject's cycle differences (columns subject,
    test, location, quantity, difference): the bias with its CI from a mixed model with the
    subject as a random effect, limits of agreement for repeated measures with the subjects
    as the groups (Bland & Altman 2007), and Wilcoxon over the subject means."""
    import warnings

    # importing statsmodels sets its own warning filters: done before ours are set below
    import statsmodels.formula.api  # noqa: F401
    from scipy import stats

    rows = []
    for (test, location, quantity), part in cycles.groupby(["test", "location", "quantity"],
                                                           sort=False):
        with warnings.catch_warnings():  # boundary fits (no between-subject variance) warn
            warnings.simplefilter("ignore")
            bias = study_bias(part)
        groups = [g.difference.to_numpy() for _, g in part.groupby("subject")]
        subject_means = np.array([g.mean() for g in groups])
        _, low, high = repeated_limits(groups) if len(groups) > 1 else (np.nan,) * 3
        p = (float(stats.wilcoxon(subject_means).pvalue)
             if len(subject_means) > 1 and np.any(subject_means != 0) else np.nan)
        rows.append({"test": test, "location": location, "quantity": quantity,
                     "subjects": len(groups), "cycles": len(part), "bias": bias["bias"],
                     "bias_ci_low": bias["ci_low"], "bias_ci_high": bias["ci_high"],
                     "loa_low": low, "loa_high": high, "p_wilcoxon_subjects": p})
    return pd.DataFrame(rows, columns=STUDY_COLUMNS)
