"""The paper's Tables 1-5 reproduced on a dataset (armtrack.reports.paper_tables)."""

import numpy as np

from armtrack.cli import main


def test_paper_tables_on_one_subject(tmp_path):
    from armtrack.simulate import make_demo

    root = make_demo(tmp_path / "demo", subjects=["01"],
                     tasks=("reaching", "rotation", "circle", "lambdacal"))
    out = tmp_path / "tables.md"
    assert main(["paper-tables", "--data", str(root), "--method", "armtrack",
                 "--out", str(out)]) == 0
    text = out.read_text()
    assert "Table 1" in text and "Table 2" in text and "Table 5" in text
    assert "| reaching | wrist | paper | 0.0030" in text



def test_zhou2008_rows_are_centimetres_not_metres(tmp_path):
    """The paper's own method, as the tables run it (λ from the subject's lambdacal session in
    shrugging, the shoulder-originated frame in reaching), scored against the optical
    markers: within twice the paper's RMS (wrist 0.7 cm, shoulder 0.4 cm)."""
    from armtrack.reports import paper_tables
    from armtrack.simulate import make_demo

    root = make_demo(tmp_path / "demo", subjects=["01"], profile="ideal",
                     tasks=("reaching", "shrugging", "lambdacal"))
    table = paper_tables.reproduce(root, methods=("zhou2008",)).set_index(["test", "location"])
    assert table.loc[("reaching", "wrist"), "RMS"] < 0.014
    assert table.loc[("reaching", "elbow"), "RMS"] < 0.020
    assert table.loc[("shrugging", "shoulder"), "RMS"] < 0.008
    assert table.loc[("shrugging", "wrist"), "RMS"] < 0.014


def test_the_tsv_writes_a_zero_mean_as_zero_and_keeps_small_p_values():
    import pandas as pd

    from armtrack.reports.paper_tables import _without_rounding_residue

    rows = pd.DataFrame({"Mean": [-7.18304e-18, 0.00399831, float("nan")],
                         "S.D.": [0.00469437, 1e-13, 2.0], "RMS": [0.00468784, 0.5, 2.0],
                         "p-Value": [0.69, 8.3e-75, 1e-300], "Correlation": [0.99, 1e-20, 0.5],
                         "note": ["", "", "paper"]})
    written = _without_rounding_residue(rows)
    np.testing.assert_array_equal(written["Mean"], [0.0, 0.00399831, np.nan])
    assert not np.signbit(written["Mean"][0])  # 0, not -0
    np.testing.assert_array_equal(written["S.D."], [0.00469437, 0.0, 2.0])
    # p-values and correlations are no residues
    np.testing.assert_array_equal(written["p-Value"], rows["p-Value"])
    np.testing.assert_array_equal(written["Correlation"], rows["Correlation"])


def test_a_subject_whose_row_failed_is_not_counted_and_says_why():
    """The mean is over the subjects with a result, the label says how many of how many, and
    the reason of each failure follows the table (Markdown and HTML)."""
    import pandas as pd

    from armtrack.reports import paper_tables

    ok = {"Mean": 0.001, "S.D.": 0.004, "RMS": 0.005, "Correlation": 0.99, "p-Value": 0.5}
    failed = dict.fromkeys(ok, np.nan)
    rows = pd.DataFrame([
        {"table": 1, "test": "circle", "location": "wrist", "method": "zhou2008",
         "subject": "01", **failed, "note": "only 0 complete cycle(s) of the circle; need 2"},
        {"table": 1, "test": "circle", "location": "wrist", "method": "zhou2008",
         "subject": "02", **ok, "note": None},
        {"table": 1, "test": "circle", "location": "wrist", "method": "armtrack",
         "subject": "01", **ok, "note": None},
        {"table": 1, "test": "circle", "location": "wrist", "method": "armtrack",
         "subject": "02", **{**ok, "RMS": 0.007}, "note": None}])
    table = paper_tables.tables(rows)["Table 1: wrist position (m), designed paths"]
    cells = table.set_index("source")
    assert cells.loc["zhou2008 (n=1 of 2)", "RMS"] == "0.0050"
    assert cells.loc["armtrack (n=2)", "RMS"] == "0.0060"
    why = "zhou2008, sub-01, circle wrist: only 0 complete cycle(s) of the circle; need 2"
    assert paper_tables.failures(rows) == {1: [why]}
    assert f"- {why}" in paper_tables.markdown(rows)
    assert why in paper_tables.html(rows)
