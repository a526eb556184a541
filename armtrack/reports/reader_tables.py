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


def joint_centres_line(method: dict) -> str:
    """One line for a reader on how a validation's optical joint centres were made, from
    its ``sync["joint_centres"]`` (:func:`armtrack.validation.validate.validate`): straight
    from a lab's markers (``A+B`` a midpoint), or the paper's marker model with its offsets."""
    direct = method.get("direct")
    if direct:
        named = ", ".join(f"{joint} {direct[joint]}" for joint in ("wrist", "elbow", "shoulder")
                          if joint in direct)
        return f"joint centres straight from the markers ({named}; A+B: their midpoint)"
    offset = 100.0 * float(method.get("epicondyle_offset_m", float("nan")))
    shoulder = ("a sphere fit to the humerus markers" if method.get("shoulder") == "functional"
                else "the acromion marker's offset")
    return (f"joint centres from the paper's marker model: the elbow {offset:.0f} cm medial "
            f"of the lateral epicondyle, the shoulder from {shoulder}")
