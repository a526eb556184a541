"""The paper's Tables 1-5 reproduced on a dataset, beside the published numbers.

For each subject: reaching, shrugging and rotation are tracked and validated against the
optical reference (Tables 2-5); circle and rectangle go through the designed-paths
analysis (Table 1).  Each method is run: ``armtrack`` (default) and ``zhou2008`` (the
paper's pipeline: λ fitted on the subject's ``lambdacal`` session and applied in the
shrugging test, the shoulder-originated frame in the others, as the paper did).  Rows are means over
subjects.
"""

from __future__ import annotations

from html import escape
from pathlib import Path

import numpy as np
import pandas as pd

from armtrack.core.errors import ArmtrackError, quietly
from armtrack.io import bids
from armtrack.io.markers import read_markers
from armtrack.reports.summary import subject_lambda, track_for_tables
from armtrack.validation import designed_paths, validate
from armtrack.validation.joint_centres import marker_labels

#: Zhou et al. (2008), Tables 1-5: (table, test, location) -> (mean, S.D., RMS, r, p)
PAPER = {
    (1, "circle", "wrist"): (0.006, 0.014, 0.015, 0.96, 0.48),
    (1, "rectangle", "wrist"): (0.004, 0.011, 0.012, 0.98, 0.56),
    (2, "reaching", "wrist"): (0.003, 0.006, 0.007, 0.98, 0.31),
    (2, "reaching", "elbow"): (0.006, 0.009, 0.010, 0.97, 0.43),
    (3, "reaching", "elbow flexion"): (0.41, 2.34, 2.41, 0.98, 0.44),
    (4, "shrugging", "wrist"): (-0.003, 0.006, 0.007, 0.98, 0.63),
    (4, "shrugging", "elbow"): (-0.004, 0.006, 0.005, 0.98, 0.43),
    (4, "shrugging", "shoulder"): (-0.002, 0.005, 0.004, 0.96, 0.46),
    (5, "rotation", "forearm rotation"): (0.06, 4.82, 4.83, 0.94, 0.35),
}
TITLES = {1: "Table 1: wrist position (m), designed paths",
          2: "Table 2: wrist and elbow positions (m), reaching",
          3: "Table 3: elbow flexion/extension (deg), reaching",
          4: "Table 4: joint positions (m), shrugging",
          5: "Table 5: forearm rotation (deg)"}
COLUMNS = ["Mean", "S.D.", "RMS", "Correlation", "p-Value"]
#: rows of Tables 2-5 that each optical test provides: (table, location or angle)
OPTICAL_ITEMS = {"reaching": [(2, "wrist"), (2, "elbow"), (3, "elbow flexion")],
                 "shrugging": [(4, "wrist"), (4, "elbow"), (4, "shoulder")],
                 "rotation": [(5, "forearm rotation")]}


def subject_rows(root: Path, subject: str, lengths, method: str, lambdas: dict, *,
                 markers: dict | None = None, labels: dict | None = None) -> list[dict]:
    """The table rows of one subject and method; ``markers``, ``labels``: how the optical
    recordings' markers are read (:func:`armtrack.validation.validate.validate`'s
    ``direct`` and ``labels``)."""
    lam = subject_lambda(root, subject, lengths, lambdas) if method == "zhou2008" else None
    rows = []

    def tracked(task):
        files = bids.find_recordings(root, subject=subject, task=task, tracking_system="imu")
        if not files:
            return None, None
        recording = bids.read_motion(files[0])
        result = track_for_tables(recording, lengths, method, lam, task)
        return files[0], result

    for task, shape in (("circle", "circle"), ("rectangle", "rectangle")):
        path, result = tracked(task)
        if result is None:
            continue
        try:
            analysis = designed_paths.analyse(result.wrist,
                                              1.0 / np.median(np.diff(result.time)), shape,
                                              source=str(path))
            values = analysis.table
        except ArmtrackError as exc:  # e.g. a drifting path that never lies on the desk
            values = {c: np.nan for c in COLUMNS}
            values["note"] = exc.problem
        rows.append({"table": 1, "test": task, "location": "wrist", **values})
    for task, items in OPTICAL_ITEMS.items():
        path, result = tracked(task)
        optical = bids.find_recordings(root, subject=subject, task=task,
                                       tracking_system="optical")
        if result is None or not optical:
            continue
        try:
            check = quietly(validate.validate, result,
                            read_markers(optical[0], marker_labels(labels, markers)),
                            direct=markers, labels=labels, test=task)
        except ArmtrackError as exc:
            rows += [{"table": t, "test": task, "location": loc, "note": exc.problem,
                      **{c: np.nan for c in COLUMNS}} for t, loc in items]
            continue
        positions = check.positions.set_index(check.positions.Location.str.lower())
        angles = check.angles.set_index("Quantity")
        for table_number, location in items:
            source = angles if location in angles.index else positions
            if location not in source.index:
                continue
            rows.append({"table": table_number, "test": task, "location": location,
                         **source.loc[location, COLUMNS].to_dict()})
    for row in rows:
        row.update({"subject": subject, "method": method})
    return rows


def reproduce(root: str | Path, methods=("armtrack", "zhou2008"),
              subjects: list[str] | None = None, *, markers: dict | None = None,
              labels: dict | None = None) -> pd.DataFrame:
    """Rows of Tables 1-5 per subject and method (see the module docstring); ``markers``,
    ``labels``: as :func:`subject_rows`'s."""
    root = Path(root)
    participants = bids.read_participants(root)
    chosen = subjects or list(participants.index)
    lambdas: dict = {}
    rows = []
    for subject in chosen:
        if subject not in participants.index:
            raise ArmtrackError(root / "participants.tsv", f"no row for sub-{subject}")
        lengths = (float(participants.loc[subject, "upper_arm_length"]),
                   float(participants.loc[subject, "forearm_length"]))
        for method in methods:
            rows += subject_rows(root, subject, lengths, method, lambdas, markers=markers,
                                 labels=labels)
    if not rows:
        raise ArmtrackError(root, "no reaching/shrugging/rotation/circle/rectangle sessions "
                            "with the data they need")
    return pd.DataFrame(rows)


def _cell(value, digits):
    if value is None or not np.isfinite(value):
        return "n/a"
    text = f"{value:.{digits}f}"
    return text[1:] if text.startswith("-") and not text.strip("-0.") else text  # no "-0.00"


def introduction(rows: pd.DataFrame) -> str:
    """The sentence that says how to read :func:`tables`."""
    return ("Zhou et al. (2008) next to this dataset, per method; means over subjects "
            f"({rows.subject.nunique()}). Positions in m, angles in deg; statistics per axis "
            "averaged over x, y, z (designed paths: in-plane x, y and out-of-plane z; "
            "correlation over the in-plane axes). Wilcoxon p > 0.05: no significant "
            "difference.")


_KEYS = ["table", "test", "location", "method"]
_NUMBER_OF = {title: number for number, title in TITLES.items()}


def tables(rows: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Tables 1-5, title to a table of formatted cells: ours per method (mean over the
    subjects it could be computed for, ``n`` of them; ``n of m`` where it failed for some,
    :func:`failures` says why) beside the paper's row (``source`` = ``paper``)."""
    mean = rows.groupby(_KEYS)[COLUMNS].mean().reset_index()
    scored = rows.groupby(_KEYS)["RMS"].count()  # the subjects with a result
    attempted = rows.groupby(_KEYS).size()
    out = {}
    for number, title in TITLES.items():
        part = mean[mean.table == number]
        if part.empty:
            continue
        digits = [2 if number in (3, 5) else 4] * 3 + [2, 2]
        lines = []
        for (test, location), group in part.groupby(["test", "location"], sort=False):
            paper = PAPER.get((number, test, location))
            if paper:
                lines.append([test, location, "paper",
                              *(_cell(v, d) for v, d in zip(paper, digits, strict=True))])
            for _, r in group.iterrows():
                key = (number, test, location, r.method)
                n, m = scored[key], attempted[key]
                lines.append([test, location,
                              f"{r.method} (n={n})" if n == m else f"{r.method} (n={n} of {m})",
                              *(_cell(r[c], d) for c, d in zip(COLUMNS, digits, strict=True))])
        out[title] = pd.DataFrame(lines, columns=["test", "location", "source", *COLUMNS])
    return out


def failures(rows: pd.DataFrame) -> dict[int, list[str]]:
    """Table number to why a subject's row could not be computed (``method, sub-XX, test
    location: reason``), for the rows with no result and a ``note``."""
    if "note" not in rows:
        return {}
    failed = rows[rows["RMS"].isna() & rows["note"].notna() & (rows["note"] != "")]
    out: dict[int, list[str]] = {}
    for r in failed.itertuples(index=False):
        out.setdefault(int(r.table), []).append(
            f"{r.method}, sub-{r.subject}, {r.test} {r.location}: {r.note}")
    return out


def markdown(rows: pd.DataFrame) -> str:
    """Tables 1-5 as Markdown (see :func:`tables`), each followed by its :func:`failures`."""
    lines = ["# The paper's Tables 1-5, reproduced", "", introduction(rows), ""]
    failed = failures(rows)
    for title, table in tables(rows).items():
        number = _NUMBER_OF[title]
        lines += [f"## {title}", "", "| " + " | ".join(table.columns) + " |",
                  "|" + "---|" * len(table.columns)]
        lines += ["| " + " | ".join(row) + " |" for row in table.itertuples(index=False)]
        lines.append("")
        if failed.get(number):
            lines += ["Not computed:", "", *(f"- {why}" for why in failed[number]), ""]
    return "\n".join(lines)


def html(rows: pd.DataFrame) -> str:
    """Tables 1-5 as HTML fragments (``DataFrame.to_html``), the paper's rows of class
    ``paper``."""
    parts = [f"<p>{escape(introduction(rows))}</p>"]
    failed = failures(rows)
    for title, table in tables(rows).items():
        number = _NUMBER_OF[title]
        styled = table.style.hide(axis="index").set_table_attributes("class='tables'")
        styled = styled.apply(lambda r: ["font-style: italic; color: #555" if r.source == "paper"
                                         else "" for _ in r], axis=1)
        parts += [f"<h3>{escape(title)}</h3>", styled.to_html()]
        if failed.get(number):
            parts.append("<p>Not computed:</p><ul>" + "".join(
                f"<li class='fail'>{escape(why)}</li>" for why in failed[number]) + "</ul>")
    return "\n".join(parts)


def write(root: str | Path, out: str | Path, methods=("armtrack", "zhou2008"),
          subjects=None, *, markers: dict | None = None, labels: dict | None = None) -> Path:
    """Reproduce the tables and write them as Markdown (plus a TSV of every row);
    ``markers``, ``labels``: as :func:`subject_rows`'s."""
    out = Path(out)
    rows = reproduce(root, methods, subjects, markers=markers, labels=labels)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(markdown(rows) + "\n")
    _without_rounding_residue(rows).to_csv(out.with_suffix(".tsv"), sep="\t", index=False,
                                           float_format="%.6g")
    return out


#: decimals kept of the statistics in the tables' units (m, deg) in the TSV: a zero-mean
#: residual's mean is written as 0, not as a rounding residue of 1e-17 that changes with
#: the order of a sum (which the machine's vector width and the arrays' alignment set)
TSV_DECIMALS = 12


def _without_rounding_residue(rows: pd.DataFrame) -> pd.DataFrame:
    """The rows with Mean, S.D. and RMS rounded to :data:`TSV_DECIMALS` (p-values and
    correlations as they are: a p-value of 1e-30 is no residue)."""
    rows = rows.copy()
    columns = ["Mean", "S.D.", "RMS"]
    rows[columns] = rows[columns].astype(float).round(TSV_DECIMALS) + 0.0  # + 0: no -0
    return rows
