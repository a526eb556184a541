"""The paper's Tables 1-5 reproduced on a dataset (armtrack.reports.paper_tables)."""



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

