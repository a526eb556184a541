"""The report batch on two demo subjects (every notebook, executed by papermill), the acquisition
notebook, and the batch's failure and calibration paths."""

import json
import re

import numpy as np
import numpy.testing as npt
import pandas as pd
import papermill
import pytest

from armtrack.io import bids
from armtrack.reports.batch import notebook_dir, run_batch
from armtrack.simulate import make_demo

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    return make_demo(tmp_path_factory.mktemp("demo"), subjects=["01", "02"])


# what each batch notebook writes into its subject's folder
WRITTEN_BY = {"02_calibrate_lambda": "sub-01_lambda.json",
              "03_track": "sub-01_task-reaching_armtrack_track.tsv",
              "04_validate_optical": "positions.tsv",
              "05_designed_paths": "designed_paths_armtrack.json"}


def check_executed(executed):
    """An executed notebook: papermill filled its ``parameters`` cell and no cell failed."""
    book = json.loads(executed.read_text())
    tags = [c.get("metadata", {}).get("tags", []) for c in book["cells"]]
    assert ["parameters"] in tags, executed  # the parameters cell papermill fills in
    assert any("injected-parameters" in t for t in tags), executed
    errors = [o for c in book["cells"] for o in c.get("outputs", []) if o.get("output_type")
              == "error"]
    assert not errors, (executed, errors)


@pytest.mark.slow  # real-time streaming over pseudo-terminals
def test_acquire_notebook_with_virtual_devices(tmp_path):
    executed = tmp_path / "01.ipynb"
    papermill.execute_notebook(str(notebook_dir() / "01_acquire.ipynb"), str(executed),
                               parameters={"dataset": str(tmp_path / "rec"), "subject": "07",
                                           "duration": 2.0, "out_dir": str(tmp_path),
                                           "arm": "left", "upper_arm_length": 0.31,
                                           "forearm_length": 0.265},
                               progress_bar=False, kernel_name="python3", cwd=str(tmp_path))
    check_executed(executed)
    summary = json.loads((tmp_path / "sub-07_acquired.json").read_text())
    assert summary["status"] == "complete" and summary["samples"] >= 200
    # the arm named in the notebook's parameters is in the recording's sidecar
    recording = bids.read_motion(summary["file"])
    assert recording.metadata["TrackedArm"] == "left"
    # and the subject's lengths in the dataset's participants.tsv, where tracking finds them
    from armtrack.tracking.pipeline import segment_lengths

    assert segment_lengths(summary["file"], None, None) == (0.31, 0.265)


def test_batch_on_two_subjects(demo, tmp_path):
    out = tmp_path / "reports"
    outcomes = run_batch(demo, out, subjects=["01", "02"], jobs=2, progress=False)
    assert all(o["ok"] for o in outcomes), outcomes
    # every notebook executed by papermill for each subject, each writing what it should
    folder = out / "subjects" / "sub-01"
    written = {p.name for p in folder.rglob("*")}
    for name, expected in WRITTEN_BY.items():
        for subject in ("01", "02"):
            check_executed(out / "subjects" / f"sub-{subject}" / f"{name}.ipynb")
        assert expected in written, name
    index = (out / "index.html").read_text()
    assert "sub-01" in index and "sub-02" in index and "Table 2" in index
    # the subjects' pages are for readers: neither code nor In/Out prompts
    page = (folder / "03_track.html").read_text()
    assert not re.search(r"(Out|In)\s*\[\d+\]:", page) and "step_track(" not in page
    assert "range (deg)" in page and "shoulder elevation" in page  # the range of motion
    # where the sensor axes were kept, the summary says why, and the study report tables it
    summary = json.loads((folder / "sub-01_task-reaching_armtrack_track.json").read_text())
    # (not "elbow axes ...": the rolls, or a refused fit's lag flexion axis or pronation axis)
    assert (not summary["segment frames from"].startswith("elbow axes")) == (
        "elbow axes not used because" in summary)
    # each repetition's range, from the IMUs alone: the page, the file and the summary
    assert "Range of motion per repetition" in page and "elbow flexion range (deg)" in page
    repetitions = pd.read_csv(folder / "sub-01_task-reaching_armtrack_repetitions.tsv",
                              sep="\t")
    per_repetition = summary["range of motion per repetition"]
    assert per_repetition["Count"] == repetitions.repetition.nunique() >= 3
    assert summary["repetitions"].startswith(f"{per_repetition['Count']} repetitions")
    assert "How each recording was tracked" in index
    tracked = pd.read_csv(out / "summary_tracking.tsv", sep="\t", dtype=str).fillna("")
    assert {("01", "reaching"), ("02", "rotation")} <= set(zip(tracked.subject, tracked.task, strict=True))
    npt.assert_array_equal(~tracked["segment frames from"].str.startswith("elbow axes"),
                           tracked["elbow axes not used because"] != "")
    # each recording's range of motion: the table's extremes, in the study report too
    ranges = pd.read_csv(out / "summary_range_of_motion.tsv", sep="\t", dtype={"subject": str})
    flexion = ranges[(ranges.subject == "01") & (ranges.task == "reaching")
                     & (ranges.angle == "elbow flexion")].iloc[0]
    table = pd.read_csv(folder / "sub-01_task-reaching_armtrack_track.tsv", sep="\t")
    npt.assert_allclose([flexion.least_deg, flexion.greatest_deg],
                        [table.elbow_flexion.min(), table.elbow_flexion.max()], atol=0.05)
    assert "<h2>Range of motion</h2>" in index
    assert (f"{flexion.range_deg:.1f} ({flexion.least_deg:.1f} to "
            f"{flexion.greatest_deg:.1f})") in index
    # and its repetitions' ranges, those of the repetitions file
    each = repetitions[repetitions.angle == "elbow flexion"]["range"]
    assert flexion.repetitions == per_repetition["Count"]
    npt.assert_allclose([flexion.repetition_range_mean_deg, flexion.repetition_range_sd_deg],
                        [each.mean(), each.std(ddof=1)], atol=0.05)
    assert (f"; each {flexion.repetition_range_mean_deg:.1f} ± "
            f"{flexion.repetition_range_sd_deg:.1f}") in index
    assert "<table" in index and ">paper<" in index
    assert "zhou2008 (n=2)" in index and "armtrack (n=2)" in index  # the paper's beside ours
    from importlib.metadata import version
    assert f"armtrack {version('armtrack')}." in index  # what produced the report
    assert "limits of agreement, low" in index and "loa_low" not in index  # for a reader
    # the statistics to report come first, the paper-style tables after them
    assert index.index("agreement for repeated measures") < index.index("Tables 1-5")
    study = pd.read_csv(out / "summary_agreement.tsv", sep="\t")
    # every position and angle pooled over both subjects (a repetition's range only where
    # both subjects' repetitions were cut: below)
    assert (study[study.quantity != "range"].subjects == 2).all()
    assert {"reaching", "shrugging", "rotation"} <= set(study.test)
    spanned = study[study.subjects == 2]  # one subject's row has no limits of agreement
    assert (spanned.loa_low <= spanned.bias).all() and (spanned.bias <= spanned.loa_high).all()
    # each repetition's range of motion, IMUs against markers, pooled over the subjects
    moved = study[study.quantity == "range"].set_index(["test", "location"])
    pooled = [("reaching", "elbow_flexion"), ("rotation", "forearm_rotation")]
    assert set(pooled) <= set(moved.index)
    assert (moved.loc[pooled].subjects == 2).all()
    repetitions = pd.read_csv(out / "subjects" / "sub-02" / "rotation_armtrack"
                              / "range_of_motion.tsv", sep="\t")
    rotation = repetitions[repetitions.angle == "forearm_rotation"].dropna()
    # (a cycle whose markers were hidden for over a tenth of it is left out: 2 of 4 here)
    assert len(rotation) >= 2 and (rotation.optical_range > 100).all()
    html = (out / "subjects" / "sub-02" / "04_validate_optical.html").read_text()
    assert "<img" in html and "RMS" in html
    assert "Range of motion per repetition" in html and "optical range (deg)" in html
    assert "step_validate(" not in html  # inputs hidden
    assert (out / "subjects" / "sub-01" / "04_validate_optical.ipynb").exists()
    # the paper's pipeline beside ours, computed in each subject's task on the cluster: the
    # rows the whole study's tables give in one process
    from armtrack.core.errors import quietly
    from armtrack.reports.paper_tables import COLUMNS, reproduce

    summary = pd.read_csv(out / "summary_tables.tsv", sep="\t", dtype={"subject": str})
    theirs = summary[summary.method == "zhou2008"].reset_index(drop=True)
    whole = quietly(reproduce, demo, methods=("zhou2008",), subjects=["01", "02"])
    assert list(theirs.subject) == list(whole.subject)
    assert list(theirs.test) == list(whole.test)
    npt.assert_allclose(theirs[COLUMNS].to_numpy(float), whole[COLUMNS].to_numpy(float),
                        rtol=1e-5)


def test_failing_subject_does_not_stop_the_others(demo, tmp_path):
    broken = tmp_path / "broken"
    import shutil

    shutil.copytree(demo, broken)
    for f in (broken / "sub-02" / "motion").glob("*task-lambdacal*"):
        f.unlink()
    out = tmp_path / "reports"
    # the notebook that needs the λ calibration recording only (the whole set runs above)
    outcomes = {o["subject"]: o for o in run_batch(broken, out, subjects=["01", "02"],
                                                    progress=False,
                                                    notebooks=("02_calibrate_lambda",))}
    assert outcomes["01"]["ok"] and not outcomes["02"]["ok"]
    assert (out / "subjects" / "sub-01" / "02_calibrate_lambda.html").exists()
    index = (out / "index.html").read_text()
    assert "failed" in index and "lambdacal" in index


def test_installed_notebooks_are_found_and_missing_ones_named(tmp_path, monkeypatch):
    import shutil

    from armtrack.core.errors import ArmtrackError
    from armtrack.reports import batch as report

    installed = tmp_path / "share" / "armtrack" / "notebooks"
    installed.mkdir(parents=True)
    for name in report.BATCH_NOTEBOOKS:
        shutil.copy(report.SOURCE_NOTEBOOKS / f"{name}.ipynb", installed)
    monkeypatch.setattr(report, "SOURCE_NOTEBOOKS", tmp_path / "no-checkout")
    monkeypatch.setattr(report, "INSTALLED_NOTEBOOKS", installed)
    assert report.notebook_dir() == installed  # a wheel install: the copy in <prefix>/share
    (installed / "03_track.ipynb").unlink()
    with pytest.raises(ArmtrackError, match="report notebooks not found"):
        report.notebook_dir()


def test_batch_calibrates_each_subjects_axes_first(tmp_path):
    """``report --axes-from rotation``: the tracking notebook calibrates the elbow's axes on the
    subject's rotation recording (one visit, the straps untouched: one seed, the simulator's
    mounting), and the upper arm's on its humeral rotation recording, and the validation
    notebook tracks with the file it wrote, as ``track --axes`` would; a subject without
    that recording fails with the reason."""
    from armtrack.cli import main
    from armtrack.reports.batch import step_track

    root = tmp_path / "visit"
    for task in ("rotation", "humeralrotation", "reaching"):
        assert main(["simulate", "--task", task, "--subject", "01", "--out", str(root),
                     "--seed", "8", "--profile", "realistic", "--quiet"]) == 0
    own = tmp_path / "axes.json"
    assert main(["calibrate-axes", str(bids.motion_path(root, "01", "rotation", "imu")),
                 "--humeral-rotation",
                 str(bids.motion_path(root, "01", "humeralrotation", "imu")),
                 "--out", str(own)]) == 0
    out = tmp_path / "reports"
    (outcome,) = run_batch(root, out, subjects=["01"], progress=False,
                           axes_task="rotation,humeralrotation",
                           notebooks=("03_track", "04_validate_optical"))
    assert outcome["ok"], outcome
    folder = out / "subjects" / "sub-01"
    for name in ("03_track", "04_validate_optical"):
        check_executed(folder / f"{name}.ipynb")
    written = json.loads((folder / "sub-01_axes.json").read_text())
    npt.assert_allclose(written["pronation_axis"], json.loads(own.read_text())["pronation_axis"],
                        atol=1e-12)
    summary = json.loads((folder / "sub-01_task-reaching_armtrack_track.json").read_text())
    assert "calibration" in summary["segment frames from"]
    expected = step_track(root, "01", "reaching", "armtrack", tmp_path / "alone", str(own))
    npt.assert_allclose(pd.read_csv(folder / "sub-01_task-reaching_armtrack_track.tsv",
                                    sep="\t").to_numpy(),
                        pd.read_csv(expected.file, sep="\t").to_numpy(), atol=2e-6)
    assert (folder / "reaching_armtrack" / "positions.tsv").exists()
    page = (folder / "03_track.html").read_text()
    assert "pronation axis known to (deg)" in page
    assert "upper arm&#x27;s long axis known to (deg)" in page or \
        "upper arm's long axis known to (deg)" in page
    index = (out / "index.html").read_text()
    assert "calibrated on each subject" in index and "<b>humeralrotation</b>" in index
    # a subject without the calibration task's recording: the step names it (and the batch
    # reports a failing step with its reason, as the failing-subject test shows)
    from armtrack.core.errors import ArmtrackError
    from armtrack.reports.batch import step_calibrate_axes

    with pytest.raises(ArmtrackError, match="no circle recording"):
        step_calibrate_axes(root, "01", "circle", tmp_path / "r2")


def test_the_validation_step_runs_again_into_its_own_outputs(demo, tmp_path):
    """A report made again into the same folder (``make reports`` twice): the validation
    step replaces its own tables and figures, and still refuses nothing else."""
    from armtrack.reports.batch import step_validate
    from armtrack.reports.validation_files import validation_outputs

    first = step_validate(demo, "01", ["reaching"], "armtrack", tmp_path)
    folder = tmp_path / "reaching_armtrack"
    written = {p.name for p in folder.iterdir()}
    assert {"traces.png", "positions.tsv"} <= written <= set(validation_outputs())
    again = step_validate(demo, "01", ["reaching"], "armtrack", tmp_path)
    assert {p.name for p in folder.iterdir()} == written
    npt.assert_allclose(again["reaching"].positions.RMS, first["reaching"].positions.RMS)


#: a lab's own labels for the simulator's markers the joint centres are read from
LAB_LABELS = {"wrist_centre": "WRJ", "lateral_epicondyle": "LEL", "acromion": "RSHO"}
LAB_MARKERS = {"wrist": "WRJ", "elbow": "LEL", "shoulder": "RSHO"}
OWN_MARKERS = {"wrist": "wrist_centre", "elbow": "lateral_epicondyle", "shoulder": "acromion"}


@pytest.fixture(scope="module")
def lab_dataset(demo, tmp_path_factory):
    """The demo with sub-01's optical recordings as a lab would bring them: TRC exports of
    its own labels, imported with ``armtrack import markers``."""
    import shutil

    from armtrack.cli import main
    from armtrack.io import markers

    root = tmp_path_factory.mktemp("lab")
    dataset = root / "lab"
    shutil.copytree(demo, dataset)
    for optical in bids.find_recordings(dataset, subject="01", tracking_system="optical"):
        task = bids.parse_entities(optical)["task"]
        own = markers.read_markers(optical)
        lab = markers.MarkerTable(own.sampling_frequency,
                                  {LAB_LABELS.get(k, k): v for k, v in own.positions.items()})
        export = markers.write_trc(root / f"{task}.trc", lab)
        for path in (optical, *bids.sidecar_paths(optical)):
            path.unlink()
        assert main(["import", "markers", str(export), "--out", str(dataset), "--subject",
                     "01", "--task", task]) == 0
    return dataset


def test_a_labs_imported_markers_through_the_report_batch(demo, lab_dataset, tmp_path):
    """``report --markers``: the validation notebook and the study's other-method rows read
    the lab's labels, and give what the demo's own recordings give with the same joint
    centres."""
    from armtrack.reports.batch import step_validate

    outcomes = run_batch(lab_dataset, tmp_path / "out", subjects=["01"],
                         notebooks=("04_validate_optical",), progress=False,
                         markers=LAB_MARKERS)
    assert outcomes[0]["ok"], outcomes
    folder = tmp_path / "out" / "subjects" / "sub-01"
    check_executed(folder / "04_validate_optical.ipynb")
    page = (folder / "04_validate_optical.html").read_text()
    assert "reaching: joint centres straight from the markers (wrist WRJ, elbow LEL" in page
    own = step_validate(demo, "01", ["reaching"], "armtrack", tmp_path / "own",
                        markers=OWN_MARKERS)["reaching"]
    for table, theirs, atol in (("positions", own.positions, 1e-4),
                                ("angles", own.angles, 1e-3)):
        ours = pd.read_csv(folder / "reaching_armtrack" / f"{table}.tsv", sep="\t")
        assert list(ours.iloc[:, 1]) == list(theirs.iloc[:, 1])
        npt.assert_allclose(ours.RMS, theirs.RMS, rtol=0, atol=atol)
    # the paper's pipeline beside it, in the study's tables, from the lab's markers too
    rows = pd.read_csv(tmp_path / "out" / "summary_tables.tsv", sep="\t", dtype={"subject": str})
    other = rows[(rows.method == "zhou2008") & (rows.table.isin([2, 3]))]
    assert len(other) and np.isfinite(other.RMS).all()


def test_paper_tables_read_a_labs_markers(demo, lab_dataset, tmp_path, capsys):
    from armtrack.cli import main

    out = {}
    for label, dataset, names in (("lab", lab_dataset, LAB_MARKERS),
                                  ("own", demo, OWN_MARKERS)):
        path = tmp_path / f"{label}.md"
        given = ",".join(f"{k}={v}" for k, v in names.items())
        assert main(["paper-tables", "--data", str(dataset), "--subject", "01", "--method",
                     "armtrack", "--markers", given, "--out", str(path)]) == 0
        out[label] = pd.read_csv(path.with_suffix(".tsv"), sep="\t")
    optical = out["lab"][out["lab"].table.isin([2, 3, 4, 5])]
    assert len(optical) >= 4 and optical.RMS.notna().all()
    # the TRC export rounds the markers (1e-5 deg on flexion here)
    npt.assert_allclose(out["lab"].RMS, out["own"].RMS, rtol=0, atol=1e-4)
    capsys.readouterr()
    assert main(["paper-tables", "--data", str(lab_dataset), "--subject", "01",
                 "--markers", "hand=WRJ", "--out", str(tmp_path / "x.md")]) == 2
    assert "--markers: unknown joint(s) hand" in capsys.readouterr().err


def test_only_the_validation_notebook_is_given_the_marker_names(tmp_path):
    from armtrack.reports.batch import BATCH_NOTEBOOKS, notebook_parameters

    for name in BATCH_NOTEBOOKS:
        parameters = notebook_parameters(name, tmp_path, "01", "armtrack", tmp_path,
                                         markers=LAB_MARKERS, labels={"C7": "C7X"})
        given = {k: parameters.get(k) for k in ("markers", "labels")}
        expected = ({"markers": LAB_MARKERS, "labels": {"C7": "C7X"}}
                    if name == "04_validate_optical" else {"markers": None, "labels": None})
        assert given == expected, name
