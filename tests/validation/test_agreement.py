"""Agreement statistics for repeated measures against independent computations, and the
calibration of the cycle-level test on autocorrelated errors."""

import numpy as np
import numpy.testing as npt
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from scipy import stats
from statsmodels.stats.anova import anova_lm

from armtrack.validation import agreement as ag


def _unequal_groups(seed=0):
    rng = np.random.default_rng(seed)
    return [rng.normal(rng.normal(0.3, 0.5), 0.2, size=int(rng.integers(5, 30)))
            for _ in range(12)]


def test_repeated_limits_match_a_one_way_anova():
    groups = _unequal_groups()
    frame = pd.DataFrame({"d": np.concatenate(groups),
                          "g": np.repeat(np.arange(len(groups)), [len(g) for g in groups])})
    table = anova_lm(smf.ols("d ~ C(g)", frame).fit())
    ms_between, ms_within = table["mean_sq"].iloc[0], table["mean_sq"].iloc[1]
    m = frame.groupby("g").size().to_numpy(dtype=float)
    n, k = m.sum(), len(m)
    divisor = (n**2 - (m**2).sum()) / ((k - 1) * n)
    sd = np.sqrt((ms_between - ms_within) / divisor + ms_within)
    bias, low, high = ag.repeated_limits(groups)
    npt.assert_allclose([bias, low, high], [frame.d.mean(), frame.d.mean() - 1.96 * sd,
                                            frame.d.mean() + 1.96 * sd], rtol=0, atol=1e-9)


def test_bootstrap_resamples_at_once_equal_one_at_a_time():
    # the fast path (every resample's limits from the groups' sums) against the limits of
    # each resampled list of groups
    groups = _unequal_groups(4)
    picks = np.random.default_rng(2).integers(0, len(groups), (25, len(groups)))
    fast = np.column_stack(ag.limits_from_sums(*(part[picks] for part in
                                                 ag.group_sums(groups))))
    one_by_one = [ag.repeated_limits([groups[i] for i in row]) for row in picks]
    npt.assert_allclose(fast, one_by_one, rtol=0, atol=1e-12)


def test_concordance_and_icc_against_independent_formulas():
    rng = np.random.default_rng(1)
    x = rng.normal(size=40)
    y = 0.9 * x + 0.2 + rng.normal(scale=0.3, size=40)
    cov = np.cov(x, y, ddof=0)
    npt.assert_allclose(ag.concordance(x, y),
                        2 * cov[0, 1] / (cov[0, 0] + cov[1, 1] + (x.mean() - y.mean()) ** 2),
                        atol=1e-12)
    npt.assert_allclose(ag.concordance(x, x), 1.0, atol=1e-12)
    # ICC(A,1) from a two-way ANOVA fitted by statsmodels (McGraw & Wong 1996, case 2A)
    frame = pd.DataFrame({"v": np.concatenate([x, y]), "target": np.tile(np.arange(40), 2),
                          "rater": np.repeat([0, 1], 40)})
    table = anova_lm(smf.ols("v ~ C(target) + C(rater)", frame).fit())
    msr, msc, mse = table["mean_sq"].to_numpy()[:3]
    expected = (msr - mse) / (msr + mse + 2 / 40 * (msc - mse))
    npt.assert_allclose(ag.icc_a1(x, y), expected, atol=1e-9)


def _ar1(rng, n, fs, tau, sd):
    phi = np.exp(-1.0 / (fs * tau))
    e = np.empty(n)
    e[0] = rng.normal(scale=sd)
    innovations = rng.normal(scale=sd * np.sqrt(1 - phi**2), size=n)
    for k in range(1, n):
        e[k] = phi * e[k - 1] + innovations[k]
    return e


def test_effective_sample_size_shrinks_with_autocorrelation():
    rng = np.random.default_rng(2)
    white = rng.normal(size=1000), rng.normal(size=1000)
    assert ag.effective_correlation(*white)[1] > 800
    slow = _ar1(rng, 1000, 25.0, 1.0, 1.0), _ar1(rng, 1000, 25.0, 1.0, 1.0)
    assert ag.effective_correlation(*slow)[1] < 100


def test_the_cycle_level_test_holds_its_size_on_autocorrelated_errors():
    """AR(1) errors with a 1-s correlation time, zero mean: the cycle-level t-test rejects
    in about 5 % of 300 repeats; the per-sample Wilcoxon in far more."""
    fs, seconds, period = 25.0, 60.0, 3.0
    n = int(fs * seconds)
    cycles = [slice(int(k * period * fs), int((k + 1) * period * fs))
              for k in range(int(seconds / period))]
    rng = np.random.default_rng(3)
    cycle_p, sample_p = [], []
    for _ in range(300):
        error = _ar1(rng, n, fs, 1.0, 0.005)
        cycle_p.append(ag.cycle_tests(error, cycles)[0])
        sample_p.append(stats.wilcoxon(error).pvalue)
    cycle_rate = np.mean(np.array(cycle_p) < 0.05)
    assert 0.03 <= cycle_rate <= 0.08, cycle_rate
    assert np.mean(np.array(sample_p) < 0.05) > 0.3


def test_agreement_table_rows_and_windows_without_cycles():
    rng = np.random.default_rng(4)
    n = 500
    reference = {"wrist": rng.normal(size=(n, 3)), "elbow_flexion": rng.normal(size=n)}
    tracked = {k: v + 0.01 for k, v in reference.items()}
    table = ag.agreement_table("reaching", tracked, reference, [], 25.0)
    assert list(table.columns) == ag.AGREEMENT_COLUMNS
    assert list(table.quantity) == ["x", "y", "z", "angle"]
    npt.assert_allclose(table.bias, 0.01, atol=1e-12)
    assert (table.n_cycles == n // 50).all()  # 2-s windows at 25 Hz
    assert (table.loa_low_ci_low <= table.loa_low).all() and (table.loa_low <= table.bias).all()


@pytest.mark.parametrize("subjects", [2, 5])
def test_study_bias_from_a_mixed_model(subjects):
    rng = np.random.default_rng(5)
    rows = [{"subject": s, "difference": 0.2 + offset + rng.normal(scale=0.05)}
            for s, offset in enumerate(rng.normal(scale=0.1, size=subjects)) for _ in range(8)]
    frame = pd.DataFrame(rows)
    result = ag.study_bias(frame)
    # balanced: the fixed intercept is the mean of the subject means
    npt.assert_allclose(result["bias"], frame.groupby("subject").difference.mean().mean(),
                        atol=1e-6)
    assert result["ci_low"] < result["bias"] < result["ci_high"]


def test_study_agreement_pools_the_subjects_cycles():
    rng = np.random.default_rng(6)
    rows = [{"subject": f"{s:02d}", "test": "reaching", "location": "wrist", "quantity": "x",
             "cycle": c, "difference": 0.002 + 0.001 * s + rng.normal(scale=0.001)}
            for s in range(6) for c in range(5)]
    frame = pd.DataFrame(rows)
    study = ag.study_agreement(frame)
    assert list(study.columns) == ag.STUDY_COLUMNS and study.subjects.iloc[0] == 6
    subject_means = frame.groupby("subject").difference.mean().to_numpy()
    npt.assert_allclose(study.p_wilcoxon_subjects.iloc[0], stats.wilcoxon(subject_means).pvalue,
                        atol=1e-12)
    npt.assert_allclose(study.bias.iloc[0], subject_means.mean(), atol=1e-6)
    groups = [g.difference.to_numpy() for _, g in frame.groupby("subject")]
    npt.assert_allclose([study.loa_low.iloc[0], study.loa_high.iloc[0]],
                        ag.repeated_limits(groups)[1:], atol=1e-12)
