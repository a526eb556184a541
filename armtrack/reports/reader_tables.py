"""Tables as a report's reader sees them: the agreement statistics with headings in words
and no row numbers (the TSV files keep the column names programs read)."""

from __future__ import annotations

import pandas as pd

#: the agreement statistics' columns (:mod:`armtrack.validation.agreement`) as a report
#: shows them
HEADINGS = {"n_cycles": "cycles", "bias_ci_low": "bias, 95 % CI low",
            "bias_ci_high": "bias, 95 % CI high", "loa_low": "limits of agreement, low",
            "loa_high": "limits of agreement, high", "ccc": "Lin's CCC", "icc": "ICC(A,1)",
            "p_t_cycles": "t-test p (cycles)", "p_wilcoxon_cycles": "Wilcoxon p (cycles)",
            "p_wilcoxon_subjects": "Wilcoxon p (subject means)",
            "imu_range": "IMU range (deg)", "optical_range": "optical range (deg)",
            "difference": "IMU - optical (deg)"}


def for_reader(table: pd.DataFrame, precision: int = 4):
    """``table`` with :data:`HEADINGS` for its columns, its index hidden and its numbers to
    ``precision`` decimals, a missing value as a dash (a pandas ``Styler``: a notebook
    shows it, ``.to_html()`` writes it)."""
    return (table.rename(columns=HEADINGS).style.hide(axis="index")
            .format(precision=precision, na_rep="—"))
