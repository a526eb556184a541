"""A :class:`~armtrack.validation.validate.Validation` written out as the paper's tables."""

from __future__ import annotations

import json
from pathlib import Path

from armtrack.core.errors import ArmtrackError
from armtrack.validation.validate import Validation

#: the tables a validation writes, and its figures (``.png``, made by
#: :func:`armtrack.reports.plots.validation_figures` under these names, in this order)
TABLES = ("positions.tsv", "angles.tsv", "cycles.tsv", "bland_altman.tsv", "agreement.tsv",
          "cycle_differences.tsv", "range_of_motion.tsv")
FIGURES = ("traces", "error_histograms", "bland_altman", "angle_traces", "error_over_time",
           "range_of_motion")


def validation_outputs() -> tuple[str, ...]:
    """The names of every file :func:`write_validation` may write."""
    return (*TABLES, "sync.json", *(f"{figure}.png" for figure in FIGURES))


def write_validation(result: Validation, out_dir: str | Path, *, figures: bool = True) -> dict:
    """Write ``positions.tsv``, ``angles.tsv``, ``cycles.tsv``, ``bland_altman.tsv``,
    ``agreement.tsv``, ``cycle_differences.tsv``, ``range_of_motion.tsv`` (with cycles),
    ``sync.json`` and the figures
    (:data:`FIGURES`) into ``out_dir``; nothing is written if any of them exists already."""
    out = Path(out_dir)
    for name in validation_outputs():
        if (out / name).exists():
            raise ArmtrackError(out / name, "exists already; not overwritten")
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    result.positions.to_csv(out / "positions.tsv", sep="\t", index=False, float_format="%.4f")
    written["positions"] = out / "positions.tsv"
    if len(result.angles):
        result.angles.to_csv(out / "angles.tsv", sep="\t", index=False, float_format="%.3f")
        written["angles"] = out / "angles.tsv"
    if len(result.cycles):
        result.cycles.to_csv(out / "cycles.tsv", sep="\t", index=False, float_format="%.5f")
        written["cycles"] = out / "cycles.tsv"
    result.bland_altman.to_csv(out / "bland_altman.tsv", sep="\t", index=False,
                               float_format="%.5f")
    written["bland_altman_table"] = out / "bland_altman.tsv"
    if len(result.agreement):
        result.agreement.to_csv(out / "agreement.tsv", sep="\t", index=False,
                                float_format="%.6g")
        written["agreement"] = out / "agreement.tsv"
    if len(result.cycle_differences):
        result.cycle_differences.to_csv(out / "cycle_differences.tsv", sep="\t", index=False,
                                        float_format="%.6g")
        written["cycle_differences"] = out / "cycle_differences.tsv"
    if len(result.ranges):
        result.ranges.to_csv(out / "range_of_motion.tsv", sep="\t", index=False,
                             float_format="%.4f")
        written["range_of_motion_table"] = out / "range_of_motion.tsv"
    (out / "sync.json").write_text(json.dumps(result.sync, indent=2) + "\n")
    written["sync"] = out / "sync.json"
    if figures:
        from armtrack.reports import plots  # matplotlib only when figures are wanted

        written.update(plots.validation_figures(result, out))
    return written
