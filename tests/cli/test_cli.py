"""The command line as users run it: outputs, one-line errors, exit status 2."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import numpy.testing as npt
import pandas as pd
import pytest

from armtrack.cli import main
from armtrack.io import bids
from armtrack.tracking.pipeline import TRACK_COLUMNS


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds")
    # the idealised profile: these tests check the command's contract, not accuracy
    assert main(["simulate", "--task", "reaching", "--subject", "01", "--out", str(root),
                 "--seed", "3", "--upper-arm-length", "0.31", "--forearm-length", "0.27",
                 "--profile", "ideal"]) == 0
    return root


def _imu(root):
    return bids.motion_path(root, "01", "reaching", "imu")


def _imu_of(root, subject):
    return bids.motion_path(root, subject, "reaching", "imu")


def test_simulate_writes_bids(dataset):
    assert (dataset / "participants.tsv").exists()
    assert (dataset / "dataset_description.json").exists()
    assert bids.motion_path(dataset, "01", "reaching", "optical").exists()
    assert bids.read_participants(dataset).loc["01", "upper_arm_length"] == 0.31


def test_realistic_simulation_writes_tape_measured_lengths(tmp_path):
    assert main(["simulate", "--task", "reaching", "--subject", "02", "--out", str(tmp_path),
                 "--seed", "3", "--upper-arm-length", "0.31", "--forearm-length", "0.27",
                 "--no-optical", "--profile", "realistic"]) == 0
    measured = bids.read_participants(tmp_path).loc["02"]
    errors = np.array([measured.upper_arm_length - 0.31, measured.forearm_length - 0.27])
    assert 0 < np.abs(errors).max() < 0.04  # about 1 cm, never exact
    meta = json.loads(bids.sidecar_paths(_imu_of(tmp_path, "02"))[1].read_text())
    assert meta["SampleTiming"] == "interval"  # period-mean samples, as real sensors


def test_track_output_contract(dataset, tmp_path, capsys):
    out = tmp_path / "track.tsv"
    assert main(["track", str(_imu(dataset)), "--out", str(out)]) == 0
    table = pd.read_csv(out, sep="\t")
    assert list(table.columns[:12]) == TRACK_COLUMNS[:12]
    assert list(table.columns) == TRACK_COLUMNS
    rec = bids.read_motion(_imu(dataset))
    assert len(table) == rec.n_samples
    npt.assert_allclose(table.time, rec.time, rtol=1e-05, atol=1e-08)
    # lengths came from participants.tsv: the straight arm at the start is 0.58 m long
    npt.assert_allclose(np.linalg.norm(table[['wrist_x', 'wrist_y', 'wrist_z']].iloc[0]), 0.58, rtol=1e-05, atol=0.005)
    assert main(["track", str(_imu(dataset)), "--method", "zhou2008", "--shoulder", "fixed",
                 "--upper-arm-length", "0.3", "--forearm-length", "0.25",
                 "--out", str(tmp_path / "z.tsv")]) == 0
    z = pd.read_csv(tmp_path / "z.tsv", sep="\t")
    npt.assert_allclose(np.linalg.norm(z[['wrist_x', 'wrist_y', 'wrist_z']].iloc[0]), 0.55, rtol=1e-05, atol=0.005)
    # the simulator's sidecar says its rows are instants; read as intervals they lag
    assert main(["track", str(_imu(dataset)), "--rate-timing", "interval",
                 "--out", str(tmp_path / "i.tsv")]) == 0
    lagged = pd.read_csv(tmp_path / "i.tsv", sep="\t")
    assert 0 < np.abs(lagged.elbow_flexion - table.elbow_flexion).max() < 20


def test_track_tables_each_repetitions_range(dataset, tmp_path, capsys):
    """Beside the track table: one row per repetition and angle, the same count in the
    sidecar; a repetitions file already there is refused before anything is written."""
    out = tmp_path / "sub-01_task-reaching_desc-armtrack_track.tsv"
    assert main(["track", str(_imu(dataset)), "--out", str(out)]) == 0
    said = capsys.readouterr().out
    written = tmp_path / "sub-01_task-reaching_desc-armtrack_repetitions.tsv"
    table = pd.read_csv(written, sep="\t")
    assert list(table.columns) == ["repetition", "start", "stop", "angle", "least",
                                   "greatest", "range"]
    sidecar = json.loads(out.with_suffix(".json").read_text())["Repetitions"]
    assert sidecar["Count"] == table.repetition.nunique() >= 3
    assert f"{sidecar['Count']} repetitions" in said and written.name in said
    flexion = table[table.angle == "elbow flexion"]
    npt.assert_allclose(flexion["range"], flexion.greatest - flexion.least, atol=2e-4)
    npt.assert_allclose(sidecar["RangeOfMotion"]["elbow flexion"]["MeanRangeDeg"],
                        flexion["range"].mean(), atol=0.05)
    assert np.all(flexion.start.to_numpy()[1:] >= flexion.stop.to_numpy()[:-1])
    # --repetitions off: none cut, the sidecar says so, no repetitions file
    off = tmp_path / "off_track.tsv"
    assert main(["track", str(_imu(dataset)), "--out", str(off), "--repetitions", "off",
                 "--quiet"]) == 0
    assert json.loads(off.with_suffix(".json").read_text())["Repetitions"] == {
        "Count": 0, "CutOn": None, "Why": "not cut (--repetitions off)", "RangeOfMotion": {}}
    assert not (tmp_path / "off_repetitions.tsv").exists()
    again = tmp_path / "again_track.tsv"
    (tmp_path / "again_repetitions.tsv").write_text("kept\n")
    assert main(["track", str(_imu(dataset)), "--out", str(again)]) == 2
    assert "again_repetitions.tsv: exists already" in capsys.readouterr().err
    assert not again.exists() and (tmp_path / "again_repetitions.tsv").read_text() == "kept\n"


@pytest.mark.parametrize("frames", ["elbow-axes", "rolls"])
def test_track_segment_frames_option(tmp_path, frames):
    """``--segment-frames rolls`` keeps the sensor axes as the bones; the default fits the
    elbow's axes where that holds (a rotation task, sensors strapped off their bones)."""
    from armtrack.simulate import Realism, simulate_task
    from armtrack.tracking.pipeline import track

    session = simulate_task("rotation", fs=25.0, seed=3, optical=False,
                            realism=Realism.only("strap_tilt"))
    path = bids.motion_path(tmp_path, "01", "rotation", "imu")
    bids.write_motion(path, session.imu)
    out = tmp_path / "track.tsv"
    assert main(["track", str(path), "--out", str(out), "--upper-arm-length", "0.3",
                 "--forearm-length", "0.26", "--segment-frames", frames, "--quiet"]) == 0
    table = pd.read_csv(out, sep="\t")
    expected = track(bids.read_motion(path), 0.3, 0.26, fit_axes=frames == "elbow-axes")
    assert expected.info.alignment == ("elbow axes" if frames == "elbow-axes" else "rolls")
    npt.assert_allclose(table.forearm_rotation, np.rad2deg(expected.forearm_rotation),
                        atol=1e-4)



def test_left_arm_from_simulate_to_track(tmp_path, capsys):
    """``simulate --arm left`` names the arm in participants.tsv and the sidecar; ``track``
    reads it, says so in the table's JSON and on screen, and ``--arm`` overrides it; the
    left table is the right arm's mirror image (x negated) with the same angles."""
    data = tmp_path / "data"
    for subject, side in (("01", "right"), ("02", "left")):
        assert main(["simulate", "--task", "reaching", "--duration", "20", "--seed", "4",
                     "--no-optical", "--subject", subject, "--arm", side, "--out",
                     str(data)]) == 0
    assert bids.read_participants(data).loc["02", "arm"] == "left"
    tables = {}
    for subject in ("01", "02"):
        out = tmp_path / f"track{subject}.tsv"
        assert main(["track", str(bids.motion_path(data, subject, "reaching", "imu")),
                     "--out", str(out)]) == 0
        tables[subject] = pd.read_csv(out, sep="\t")
        sidecar = json.loads(out.with_suffix(".json").read_text())
        assert sidecar["TrackedArm"] == ("left" if subject == "02" else "right")
        # what produced it, as the installed package names itself
        assert sidecar["GeneratedBy"] == [{"Name": "armtrack", "Version": _installed_version()}]
    description = json.loads((data / "dataset_description.json").read_text())
    assert description["GeneratedBy"][0]["Version"] == _installed_version()
    assert "of a left arm" in capsys.readouterr().out
    left, right = tables["02"], tables["01"]
    npt.assert_allclose(left.wrist_x, -right.wrist_x, atol=1e-6)
    npt.assert_allclose(left[["wrist_y", "wrist_z", "elbow_flexion", "forearm_rotation"]],
                        right[["wrist_y", "wrist_z", "elbow_flexion", "forearm_rotation"]],
                        atol=1e-4)
    # --arm overrides what the dataset says
    out = tmp_path / "told_right.tsv"
    assert main(["track", str(bids.motion_path(data, "02", "reaching", "imu")), "--arm",
                 "right", "--out", str(out), "--quiet"]) == 0
    assert json.loads(out.with_suffix(".json").read_text())["TrackedArm"] == "right"
    # the sidecar is an output too: never overwritten
    (tmp_path / "again.json").write_text("{}")
    assert main(["track", str(bids.motion_path(data, "01", "reaching", "imu")), "--out",
                 str(tmp_path / "again.tsv")]) == 2
    assert "again.json: exists already" in capsys.readouterr().err
    assert (tmp_path / "again.json").read_text() == "{}"
    assert not (tmp_path / "again.tsv").exists()

def test_orientation_output(dataset, tmp_path):
    out = tmp_path / "q.tsv"
    assert main(["orientation", str(_imu(dataset)), "--point", "forearm", "--out", str(out)]) == 0
    q = pd.read_csv(out, sep="\t")
    assert list(q.columns) == ["time", "qw", "qx", "qy", "qz"]
    npt.assert_allclose(np.linalg.norm(q[['qw', 'qx', 'qy', 'qz']], axis=1), 1, rtol=1e-05, atol=1e-06)
    truth = pd.read_csv(dataset / "derivatives/simulation/sub-01/motion/sub-01_task-reaching_truth.tsv",
                        sep="\t")
    from armtrack.core.rotations import to_rotation

    err = (to_rotation(q[["qw", "qx", "qy", "qz"]].to_numpy()).inv()
           * to_rotation(truth[[f"forearm_q{c}" for c in "wxyz"]].to_numpy())).magnitude()
    assert np.rad2deg(np.sqrt(np.mean(err**2))) < 3.0
    raw = tmp_path / "q_interval.tsv"
    assert main(["orientation", str(_imu(dataset)), "--point", "forearm", "--rate-timing",
                 "interval", "--out", str(raw)]) == 0
    assert len(pd.read_csv(raw, sep="\t")) == len(q)


def _error_of(argv, capsys):
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.err.strip()


def test_errors_are_one_line_with_exit_2(dataset, tmp_path, capsys):
    imu = _imu(dataset)
    out = tmp_path / "x.tsv"
    code, err = _error_of(["track", str(tmp_path / "none_motion.tsv"), "--out", str(out)], capsys)
    assert code == 2 and "none_motion.tsv" in err and err.count("\n") == 0
    # a file named at the filesystem's top, with no dataset folders above it
    top = Path(tmp_path.anchor) / "armtrack-none_motion.tsv"
    code, err = _error_of(["track", str(top), "--out", str(out)], capsys)
    assert code == 2 and "armtrack-none_motion.tsv" in err and err.count("\n") == 0
    # an existing output is never overwritten
    out.write_text("precious")
    code, err = _error_of(["track", str(imu), "--out", str(out)], capsys)
    assert code == 2 and "not overwritten" in err and out.read_text() == "precious"
    # a single-IMU file
    single = tmp_path / "sub-09" / "motion" / "sub-09_task-reaching_tracksys-imu_motion.tsv"
    rec = bids.read_motion(imu)
    del rec.points["upper_arm"]
    bids.write_motion(single, rec)
    code, err = _error_of(["track", str(single), "--upper-arm-length", "0.3",
                           "--forearm-length", "0.26", "--out", str(tmp_path / "y.tsv")], capsys)
    assert code == 2 and "missing upper_arm" in err
    # no lengths anywhere
    code, err = _error_of(["track", str(single), "--out", str(tmp_path / "y.tsv")], capsys)
    assert code == 2 and ("segment lengths unknown" in err or "no row for sub-09" in err)
    # a mistyped path is named as missing, not as a recording without lengths
    missing = tmp_path / "sub-09_task-reachng_tracksys-imu_motion.tsv"
    code, err = _error_of(["track", str(missing), "--out", str(tmp_path / "z.tsv")], capsys)
    assert code == 2 and f"{missing}: file not found" in err
    code, err = _error_of(["simulate", "--task", "juggling", "--out", str(tmp_path)], capsys)
    assert code == 2 and "unknown task 'juggling'" in err
    # the orientation of one point of a single-IMU file needs no --point
    assert main(["orientation", str(single), "--out", str(tmp_path / "o.tsv")]) == 0


def test_console_script_no_traceback(dataset, tmp_path):
    exe = shutil.which("armtrack", path=str(__import__("pathlib").Path(sys.executable).parent))
    if exe is None:
        pytest.skip("console script not installed in this environment")
    channels, _ = bids.sidecar_paths(_imu(dataset))
    broken = tmp_path / "sub-01" / "motion"
    broken.mkdir(parents=True)
    for f in _imu(dataset).parent.glob("sub-01_task-reaching_tracksys-imu_*"):
        shutil.copy(f, broken / f.name)
    target = broken / _imu(dataset).name
    target.write_bytes(target.read_bytes()[:-25])  # truncated
    proc = subprocess.run([exe, "track", str(target), "--upper-arm-length", "0.3",
                           "--forearm-length", "0.26", "--out", str(tmp_path / "t.tsv")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "truncated file" in proc.stderr
    assert not (tmp_path / "t.tsv").exists()


def test_summary_on_a_dataset(dataset, capsys):
    assert main(["summary", str(dataset), "--method", "armtrack"]) == 0
    out = capsys.readouterr().out
    assert "reaching" in out and "wrist_rms_cm" in out


@pytest.mark.parametrize("task, forearm_axis", [("rotation", "this recording"),
                                                 ("reaching", "sensor x axis"),
                                                 ("circle", "sensor x axis")])
def test_track_says_where_the_forearm_axis_was_assumed(tmp_path, capsys, task, forearm_axis):
    # realistic straps sit off the bones: only a forearm that rotates shows its long axis
    root = tmp_path / "visit"
    assert main(["simulate", "--task", task, "--subject", "01", "--out", str(root),
                 "--seed", "2", "--no-optical", "--profile", "realistic", "--quiet"]) == 0
    capsys.readouterr()
    out = tmp_path / "track.tsv"
    assert main(["track", str(bids.motion_path(root, "01", task, "imu")), "--out",
                 str(out)]) == 0
    printed = capsys.readouterr().out
    sidecar = json.loads(out.with_suffix(".json").read_text())
    assert sidecar["ForearmAxis"] == forearm_axis
    assert ("calibrate-axes" in printed) == (forearm_axis == "sensor x axis")
    # where the elbow's fit was refused, the command says why, as the sidecar does (on
    # circles: the skin's lag behind the turning humerus passes for axes far off the straps)
    refused = sidecar.get("ElbowAxesRefused")
    assert (f"the segment frames keep the sensor axes: {refused}" in printed) == bool(refused)
    if task == "circle":
        assert sidecar["SegmentFrames"] == "rolls" and "from the sensor axes" in refused


def test_calibrate_axes_and_track_with_them(tmp_path, capsys):
    # a visit: the forearm rotation test, then reaching, the straps untouched (one seed:
    # the simulator's mounting); realistic, so the straps sit off the bones
    root = tmp_path / "visit"
    for task in ("rotation", "reaching"):
        assert main(["simulate", "--task", task, "--subject", "01", "--out", str(root),
                     "--seed", "8", "--no-optical", "--profile", "realistic",
                     "--quiet"]) == 0
    rotation = bids.motion_path(root, "01", "rotation", "imu")
    reaching = bids.motion_path(root, "01", "reaching", "imu")
    axes = tmp_path / "axes.json"
    assert main(["calibrate-axes", str(rotation), "--out", str(axes)]) == 0
    assert "pronation axis to" in capsys.readouterr().out
    saved = json.loads(axes.read_text())
    assert saved["subject"] == "01" and saved["side"] == "right"
    tables, ranges = {}, {}
    for label, extra in (("whole", ["--window", "0"]), ("windows", ["--window", "10"])):
        out = tmp_path / f"{label}.tsv"
        assert main(["track", str(reaching), "--axes", str(axes), "--out", str(out),
                     "--quiet", *extra]) == 0
        tables[label] = pd.read_csv(out, sep="\t")
        sidecar = json.loads(out.with_suffix(".json").read_text())
        assert sidecar["SegmentFrames"].startswith("elbow axes")
        assert "calibration" in sidecar["SegmentFrames"]
        assert sidecar["ForearmAxis"] == "axes calibration"
        ranges[label] = sidecar["RangeOfMotion"]
    # tracked in windows, the same rows as whole (positions to 1 um, angles to 1e-4 deg)
    npt.assert_allclose(tables["windows"].to_numpy(), tables["whole"].to_numpy(), atol=2e-4)
    # and the same ranges of motion, summed window by window: the table's own extremes
    assert ranges["windows"] == ranges["whole"]
    whole = tables["whole"]
    for angle, column in (("elbow flexion", "elbow_flexion"),
                          ("shoulder elevation", "shoulder_elevation")):
        found = ranges["whole"][angle]
        npt.assert_allclose([found["LeastDeg"], found["GreatestDeg"]],
                            [whole[column].min(), whole[column].max()], atol=0.05)
        assert found["Samples"] == len(whole)
    raised = whole.shoulder_elevation >= 20.0
    assert ranges["whole"]["shoulder plane of elevation"]["Samples"] == raised.sum()
    # the tracking notebook's step (its axes_file parameter): the same rows as the command
    from armtrack.reports.batch import step_track

    step = step_track(root, "01", "reaching", "armtrack", tmp_path / "notebook", str(axes))
    assert "calibration" in step.summary.loc["segment frames from", "value"]
    # the static start's gyroscope biases, as big as the ones taken off
    assert step.summary.loc["gyroscope bias taken off (deg/s)", "value"] == ", ".join(
        f"{name} {np.rad2deg(np.linalg.norm(bias)):.2f}"
        for name, bias in step.result.info.gyro_bias.items())
    assert set(step.result.info.gyro_bias) == {"upper_arm", "forearm"}
    npt.assert_allclose(pd.read_csv(step.file, sep="\t").to_numpy(),
                        tables["whole"].to_numpy(), atol=2e-6)
    # a batch of the visit, each subject calibrated on its own rotation recording: the
    # rows of --axes, and the subject's calibration beside them
    batch = tmp_path / "batch"
    assert main(["track", "--all", "--data", str(root), "--out", str(batch), "--axes-from",
                 "rotation", "--quiet"]) == 0
    assert json.loads((batch / "sub-01" / "sub-01_axes.json").read_text())["pronation_axis"] \
        == saved["pronation_axis"]
    batched = next((batch / "sub-01").glob("*task-reaching*_track.tsv"))
    assert json.loads(batched.with_suffix(".json").read_text())["RangeOfMotion"] == \
        ranges["whole"]
    npt.assert_array_equal(pd.read_csv(batched, sep="\t").to_numpy(),
                           tables["whole"].to_numpy())
    code = main(["track", "--all", "--data", str(root), "--out", str(tmp_path / "b2"),
                 "--axes-from", "circle", "--quiet"])
    assert code == 1 and "sub-01 failed: ArmtrackError" in capsys.readouterr().out
    # refused, one line, exit 2, nothing written: a recording without forearm rotation as
    # a calibration, an existing output, the axes with another method, a file not ours
    for argv, expected in (
            (["calibrate-axes", str(reaching), "--out", str(tmp_path / "a2.json")],
             "hardly rotates"),
            (["calibrate-axes", str(rotation), "--out", str(axes)], "exists already"),
            (["track", str(reaching), "--axes", str(axes), "--method", "vqf", "--out",
              str(tmp_path / "v.tsv")], "armtrack method"),
            (["track", str(reaching), "--axes", str(reaching), "--out",
              str(tmp_path / "x.tsv")], "invalid JSON"),
            (["track", str(reaching), "--axes", str(axes), "--arm", "left", "--out",
              str(tmp_path / "l.tsv")], "right arm, the recording of a left arm"),
            (["track", "--all", "--data", str(root), "--out", str(tmp_path / "v"),
              "--axes-from", "rotation", "--method", "vqf"], "not of vqf"),
            (["track", str(reaching), "--axes-from", "rotation", "--out",
              str(tmp_path / "x.tsv")], "applies to --all"),
            (["report", "--all", "--data", str(root), "--out", str(tmp_path / "r"),
              "--axes-from", "rotation", "--method", "zhou2008"], "not of zhou2008")):
        code, err = _error_of(argv, capsys)
        assert code == 2 and expected in err and err.count("\n") == 0, err
    assert not any((tmp_path / name).exists() for name in ("a2.json", "v.tsv", "x.tsv",
                                                           "l.tsv", "v", "r"))
    assert json.loads(axes.read_text()) == saved


def test_calibrate_axes_with_the_humeral_rotation_test(tmp_path, capsys):
    # a visit with both calibration tests, the straps untouched: the upper arm's long axis
    # joins the elbow's, from the command line and in a batch
    root = tmp_path / "visit"
    for task in ("rotation", "humeralrotation", "reaching"):
        assert main(["simulate", "--task", task, "--subject", "01", "--out", str(root),
                     "--seed", "8", "--no-optical", "--profile", "realistic",
                     "--quiet"]) == 0
    rotation, humeral, reaching = (bids.motion_path(root, "01", task, "imu") for task in
                                   ("rotation", "humeralrotation", "reaching"))
    axes = tmp_path / "axes.json"
    capsys.readouterr()
    assert main(["calibrate-axes", str(rotation), "--humeral-rotation", str(humeral),
                 "--out", str(axes)]) == 0
    printed = capsys.readouterr().out
    assert "the upper arm's long axis to" in printed and "taken out" in printed
    saved = json.loads(axes.read_text())
    assert saved["upper_arm_axis_source"] == str(humeral)
    out = tmp_path / "track.tsv"
    assert main(["track", str(reaching), "--axes", str(axes), "--out", str(out),
                 "--quiet"]) == 0
    assert json.loads(out.with_suffix(".json").read_text())["UpperArmAxis"] == \
        "axes calibration"
    # a batch: with the humeral rotation task named, its recording gives the upper arm's
    # axis; not named, it is only tracked (a range-of-motion test the elbow may have left
    # the trunk in would tilt the axis)
    for axes_from, upper in (("rotation,humeralrotation", saved["upper_arm_axis"]),
                             ("rotation", None)):
        batch = tmp_path / f"batch-{axes_from}"
        assert main(["track", "--all", "--data", str(root), "--out", str(batch),
                     "--axes-from", axes_from, "--quiet"]) == 0
        batched = json.loads((batch / "sub-01" / "sub-01_axes.json").read_text())
        assert (batched["upper_arm_axis"] is None) == (upper is None)
        if upper is not None:
            npt.assert_allclose(batched["upper_arm_axis"], upper)
    code = main(["track", "--all", "--data", str(root), "--out", str(tmp_path / "b3"),
                 "--axes-from", "rotation,shrugging", "--quiet"])
    assert code == 1 and "no shrugging recording" in capsys.readouterr().out
    # a recording without humeral rotation: one line, exit 2, nothing written
    code, err = _error_of(["calibrate-axes", str(rotation), "--humeral-rotation",
                           str(reaching), "--out", str(tmp_path / "a2.json")], capsys)
    assert code == 2 and "no upper-arm axis" in err and err.count("\n") == 0, err
    assert str(reaching) in err and not (tmp_path / "a2.json").exists()


def test_calibrate_lambda_and_track_with_it(dataset, tmp_path, capsys):
    assert main(["simulate", "--task", "lambdacal", "--subject", "01", "--out", str(dataset),
                 "--seed", "4", "--upper-arm-length", "0.31", "--forearm-length", "0.27",
                 "--no-optical", "--profile", "ideal"]) == 0
    cal_file = bids.motion_path(dataset, "01", "lambdacal", "imu")
    lam = tmp_path / "lambda.json"
    assert main(["calibrate-lambda", str(cal_file), "--out", str(lam)]) == 0
    assert "λ = diag(" in capsys.readouterr().out
    out = tmp_path / "paper.tsv"
    assert main(["track", str(_imu(dataset)), "--method", "zhou2008", "--lambda", str(lam),
                 "--out", str(out)]) == 0
    assert len(pd.read_csv(out, sep="\t")) == bids.read_motion(_imu(dataset)).n_samples
    # without λ the paper's method refuses, naming the way out
    code, err = _error_of(["track", str(_imu(dataset)), "--method", "zhou2008",
                           "--out", str(tmp_path / "p2.tsv")], capsys)
    assert code == 2 and "--lambda" in err
    # a calibration made on a recording whose shoulder is not still is refused
    code, err = _error_of(["calibrate-lambda", str(_imu(dataset)), "--out",
                           str(tmp_path / "l2.json")], capsys)
    assert code == 2 and "repetitions" in err and not (tmp_path / "l2.json").exists()
    # a λ file from another subject
    data = __import__("json").loads(lam.read_text())
    data["subject"] = "02"
    other = tmp_path / "other.json"
    other.write_text(__import__("json").dumps(data))
    code, err = _error_of(["track", str(_imu(dataset)), "--method", "zhou2008", "--lambda",
                           str(other), "--out", str(tmp_path / "p3.tsv")], capsys)
    assert code == 2 and "sub-02" in err
    code, err = _error_of(["track", str(_imu(dataset)), "--lambda", str(tmp_path / "nope.json"),
                           "--out", str(tmp_path / "p4.tsv")], capsys)
    assert code == 2 and "not found" in err


def test_track_relative_heading_option(tmp_path):
    """Without magnetometers the forearm's relative heading is found by default and said in
    the sidecar; ``--relative-heading off`` keeps the hinge correction alone (34 deg of
    flexion error on this subject: its sensors' 6D headings start 80 deg apart); ``on``
    looks for it with magnetometers too."""
    from armtrack.io.track_table import track_sidecar_path
    from armtrack.simulate import Realism, random_geometry, simulate_task

    session = simulate_task("reaching", random_geometry(np.random.default_rng(1000)),
                            fs=25.0, seed=0, optical=False, realism=Realism.ideal())
    nine_d = bids.motion_path(tmp_path, "01", "reaching", "imu")
    bids.write_motion(nine_d, session.imu)
    for point in session.imu.points.values():
        point.mag = None
    six_d = bids.motion_path(tmp_path, "02", "reaching", "imu")
    bids.write_motion(six_d, session.imu)
    truth = session.truth.elbow_flexion.to_numpy()
    said, error = {}, {}
    for name, path, option in (("6D", six_d, "auto"), ("6D off", six_d, "off"),
                               ("9D on", nine_d, "on"), ("9D", nine_d, "auto")):
        out = tmp_path / f"{name.replace(' ', '_')}.tsv"
        assert main(["track", str(path), "--out", str(out), "--upper-arm-length", "0.3",
                     "--forearm-length", "0.26", "--relative-heading", option,
                     "--quiet"]) == 0
        said[name] = json.loads(track_sidecar_path(out).read_text()).get("RelativeHeading")
        flexion = pd.read_csv(out, sep="\t").elbow_flexion.to_numpy()
        error[name] = float(np.sqrt(np.mean((flexion - truth) ** 2)))
    assert said["6D"]["estimated"] is True and said["9D on"]["estimated"] is True
    assert said["6D off"] is None and said["9D"] is None
    assert error["6D"] < 1.0 < 10.0 < error["6D off"]


def _installed_version() -> str:
    from importlib.metadata import version

    return version("armtrack")


def test_version_is_the_installed_packages():
    """``armtrack --version`` says the version the installed package's metadata gives (the
    one pyproject.toml takes from ``armtrack.__version__``), and exits 0."""
    exe = shutil.which("armtrack", path=str(Path(sys.executable).parent))
    done = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0
    assert done.stdout.strip() == f"armtrack {_installed_version()}"


@pytest.mark.parametrize("argv, subjects", [
    (["--all"], None),
    (["--subject", "02"], ["02"]),
    (["--all", "--subject", "02", "--subject", "03"], ["02", "03"]),  # as track --all takes it
])
def test_report_reports_the_subjects_asked_for(monkeypatch, tmp_path, argv, subjects):
    """``report --all --subject S`` reports S only (it reported every subject)."""
    from armtrack.reports import batch

    asked = {}

    def run_batch(dataset, out, *, subjects=None, **options):
        asked["subjects"] = subjects
        return []

    monkeypatch.setattr(batch, "run_batch", run_batch)
    assert main(["report", *argv, "--data", str(tmp_path), "--out", str(tmp_path / "r"),
                 "--quiet"]) == 0
    assert asked["subjects"] == subjects


def test_ctrl_c_before_the_command_begins_is_one_line(monkeypatch, capsys):
    # while the command line imports the package (or closes its cluster), outside the
    # command's own handling: the same line and status, no traceback
    import armtrack.cli as cli

    def interrupted(**_):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "main", interrupted)
    # the collector left as it is in this process (run pauses it for the program's imports)
    monkeypatch.setattr(cli.garbage, "pause_while_importing", lambda: None)
    with pytest.raises(SystemExit) as stopped:
        cli.run()
    assert stopped.value.code == 130
    assert capsys.readouterr().err == "armtrack: interrupted\n"
