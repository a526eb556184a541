"""Validation against optical data: readers, joint centres, sync, statistics, designed paths."""

import json
import warnings

import numpy as np
import numpy.testing as npt
import pandas as pd
import pytest
from scipy import stats as sps
from scipy.spatial.transform import Rotation

from armtrack.cli import main
from armtrack.core import cycles as cycle_cutting
from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.io import bids, markers
from armtrack.io.markers import read_markers
from armtrack.io.track_table import read_track_table
from armtrack.reports.validation_files import write_validation
from armtrack.simulate import OpticalSettings, simulate_task
from armtrack.validation import designed_paths, joint_centres, stats, sync
from armtrack.validation.validate import validate
from tests.conftest import GEOMETRY, shared


def test_statistics_against_hand_values_and_scipy():
    est = np.array([[1.0, 2.0], [2.0, 2.5], [4.0, 2.0], [3.5, 3.0], [5.0, 4.0]])
    ref = np.array([[1.5, 2.0], [2.0, 2.0], [3.0, 2.5], [3.0, 3.5], [4.0, 4.5]])
    table = stats.axis_agreement(est, ref)
    diff = est[:, 0] - ref[:, 0]  # 0.5 - 0 + 1 + 0.5 + 1 with signs
    npt.assert_allclose(table.Mean[0], np.mean(diff), rtol=1e-05, atol=1e-08)
    npt.assert_allclose(table.Mean[0], 0.4, rtol=1e-05, atol=1e-08)
    npt.assert_allclose(table['S.D.'][0], np.sqrt(np.sum((diff - 0.4) ** 2) / 4), rtol=1e-05, atol=1e-08)
    npt.assert_allclose(table.RMS[0], np.sqrt((0.25 + 0 + 1 + 0.25 + 1) / 5), rtol=1e-05, atol=1e-08)
    npt.assert_allclose(table.Correlation[0], sps.pearsonr(est[:, 0], ref[:, 0]).statistic, rtol=1e-05, atol=1e-08)
    npt.assert_allclose(table['p-Value'][1], sps.wilcoxon(est[:, 1], ref[:, 1]).pvalue, rtol=1e-05, atol=1e-08)
    row = stats.agreement(est, ref)
    npt.assert_allclose(row['RMS'], table.RMS.mean(), rtol=1e-05, atol=1e-08)
    ba = stats.bland_altman(est, ref)
    npt.assert_allclose(ba.upper[0] - ba.bias[0], 1.96 * table['S.D.'][0], rtol=1e-05, atol=1e-08)
    # NaN rows are dropped, not propagated
    est_nan = np.vstack([est, [np.nan, 1.0]])
    ref_nan = np.vstack([ref, [1.0, 1.0]])
    npt.assert_allclose(stats.agreement(est_nan, ref_nan)['RMS'], row['RMS'], rtol=1e-05, atol=1e-08)


def test_cycle_segmentation():
    fs = 25.0
    t = np.arange(0, 20, 1 / fs)
    signal = np.sin(2 * np.pi * 0.5 * t) + 0.05 * np.random.default_rng(0).normal(size=t.size)
    cycles = cycle_cutting.segment_cycles(signal, fs)
    assert len(cycles) == 9  # 10 troughs in 20 s at 0.5 Hz
    lengths = [c.stop - c.start for c in cycles]
    npt.assert_allclose(lengths, 50, rtol=1e-05, atol=6)
    npt.assert_allclose(np.mean(lengths), 50, rtol=0, atol=1)


def test_cycles_of_repetitions_away_from_the_start():
    fs = 50.0
    t = np.arange(0, 30, 1 / fs)
    posture = np.clip((t - 2) / 2, 0, 1) * np.clip((28 - t) / 2, 0, 1)  # out, hold, back
    path = np.zeros((len(t), 3))
    path[:, 2] = 0.5 * posture  # the big move into the working posture
    held = (t > 5) & (t < 25)
    path[held, 0] = 0.05 * np.sin(2 * np.pi * 0.5 * (t[held] - 5))  # 10 repetitions
    whole = cycle_cutting.principal_signal(path)
    assert cycle_cutting.segment_cycles(whole, fs) == []  # whole path: none
    span = cycle_cutting.active_span(path, int(2 * fs))
    assert abs(span.start - 3 * fs) <= 1 and abs(span.stop - 27 * fs) <= 1
    along = cycle_cutting.principal_signal(path[span], 1)  # the repetitions' direction
    cycles = cycle_cutting.segment_cycles(along, fs)
    assert len(cycles) == 9 and all(abs(c.stop - c.start - 2 * fs) <= 1 for c in cycles)
    assert cycle_cutting.regular_cycles(cycles)
    assert not cycle_cutting.regular_cycles([slice(0, 10), slice(10, 40), slice(40, 45)])


def test_rotation_cycles_follow_the_forearm(tmp_path):
    from armtrack.io import bids
    from armtrack.simulate import write_session

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task("rotation", GEOMETRY, seed=4, optical=OpticalSettings())
    written = write_session(tmp_path, "01", session)
    bids.write_participants(tmp_path, pd.DataFrame(
        {"upper_arm_length": [GEOMETRY.upper_arm_length],
         "forearm_length": [GEOMETRY.forearm_length]}, index=["01"]))
    out = tmp_path / "track.tsv"
    assert main(["track", str(written["imu"]), "--out", str(out), "--quiet"]) == 0
    result = validate(read_track_table(out), read_markers(written["optical"]))
    assert result.sync["cycle_signal"] == "forearm_rotation" and result.sync["cycles"] >= 3
    rotation = result.cycles[result.cycles["quantity"] == "forearm_rotation"]
    assert len(rotation) == result.sync["cycles"] and (rotation["RMS"] < 5).all()


def test_rigid_transform_and_lag_recovered():
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(200, 3))
    rot = Rotation.from_euler("zyx", [40, -10, 5], degrees=True).as_matrix()
    moved = pts @ rot.T + [0.3, -1.0, 2.0]
    r, t, out = sync.align({"a": moved}, {"a": pts})
    npt.assert_allclose(r, rot, rtol=1e-05, atol=1e-08)
    npt.assert_allclose(t, [0.3, -1.0, 2.0], rtol=1e-05, atol=1e-08)
    npt.assert_allclose(out['a'], moved, rtol=1e-05, atol=1e-08)
    fs_imu, fs_opt, true_lag = 25.0, 200.0, 0.437
    t_imu = np.arange(0, 20, 1 / fs_imu)
    t_opt = np.arange(0, 22, 1 / fs_opt)
    shape = lambda x: np.sin(1.3 * x) + 0.5 * np.sin(3.1 * x + 1)  # noqa: E731
    lag = sync.estimate_lag(shape(t_imu), fs_imu, shape(t_opt - true_lag), fs_opt)
    npt.assert_allclose(lag.seconds, true_lag, rtol=0, atol=0.005)
    assert lag.correlation > 0.99
    with pytest.raises(ArmtrackError, match="edge of the"):
        sync.estimate_lag(shape(t_imu), fs_imu, shape(t_opt - 1.2), fs_opt, max_lag=1.0)


def _lag_scores_by_loop(a, b, lags):
    """The normalised cross-correlation lag by lag, as the definition reads (the reference
    the FFT path is checked against)."""
    scores = np.full(len(lags), -np.inf)
    for i, lag in enumerate(lags):
        lo, hi = max(0, -lag), min(len(a), len(b) - lag)
        if hi - lo < 0.5 * len(a):
            continue
        seg_b = b[lo + lag:hi + lag]
        valid = np.isfinite(seg_b)
        if valid.sum() < 0.7 * len(a):
            continue
        seg_a = a[lo:hi][valid] - a[lo:hi][valid].mean()
        seg_b = seg_b[valid] - seg_b[valid].mean()
        denominator = np.linalg.norm(seg_a) * np.linalg.norm(seg_b)
        if denominator > 0:
            scores[i] = float(seg_a @ seg_b) / denominator
    return scores


@pytest.mark.parametrize("imu, optical, steps", [
    (500, 520, 100),     # the usual: the optical recording a little longer
    (2000, 1500, 1200),  # optical much shorter than the IMU: no lag overlaps enough
    (300, 200, 400),     # lags beyond both ends
    (4000, 4100, 300),
])
def test_lag_correlations_equal_the_loop_over_lags(imu, optical, steps):
    rng = np.random.default_rng(imu)
    t = np.arange(max(imu, optical) + 50)
    x = np.sin(t / 37.0) + 0.3 * np.sin(t / 5.3) + 0.1 * rng.normal(size=len(t)) + 0.8
    a = x[:imu] - x[:imu].mean()
    b = x[17:17 + optical].copy()
    b[rng.random(optical) < 0.1] = np.nan  # scattered occlusions and a long one
    b[optical // 3:optical // 3 + optical // 10] = np.nan
    lags = np.arange(-steps, steps + 1)
    expected = _lag_scores_by_loop(a, b, lags)
    scores = sync.lag_correlations(a, b, lags)
    npt.assert_array_equal(np.isfinite(scores), np.isfinite(expected))
    npt.assert_allclose(scores[np.isfinite(expected)], expected[np.isfinite(expected)],
                        rtol=0, atol=1e-12)
    npt.assert_array_equal(scores[~np.isfinite(expected)], -np.inf)


def _cycles_one_by_one(estimate, reference, cycles):
    rows = []
    for k, cycle in enumerate(cycles):
        row = stats.agreement(estimate[cycle], reference[cycle])
        row.update({"cycle": k + 1, "start": cycle.start, "stop": cycle.stop})
        rows.append(row)
    return pd.DataFrame(rows)


@pytest.mark.parametrize("axes, lengths", [
    (3, (30, 40, 60, 80)),   # positions; cycles either side of scipy's exact/normal switch
    (1, (10, 12, 50, 51)),   # angles; short cycles (25 Hz)
])
def test_cycle_agreement_equals_agreement_of_each_cycle(axes, lengths):
    rng = np.random.default_rng(axes)
    n = 8000
    reference = rng.normal(size=(n, axes))
    estimate = reference + 0.1 * rng.normal(size=(n, axes)) + 0.02
    estimate[rng.random(n) < 0.05, 0] = np.nan  # occlusions: cycles of every valid length
    estimate[100:160] = reference[100:160]       # a cycle with no difference
    estimate[300:380, 0] = 1.0                   # a constant estimate: no correlation
    estimate[500:520] = np.round(estimate[500:520], 1)  # tied and zero differences
    reference[500:520] = np.round(reference[500:520], 1)
    cuts = np.cumsum(rng.choice(lengths, size=n // 20))
    cuts = cuts[cuts < n]
    cycles = [slice(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    expected = _cycles_one_by_one(estimate, reference, cycles)
    found = stats.cycle_agreement(estimate, reference, cycles)
    assert list(found.columns) == list(expected.columns)
    for column in expected.columns:
        npt.assert_allclose(found[column].to_numpy(float), expected[column].to_numpy(float),
                            rtol=0, atol=1e-12, err_msg=column)


def test_resampling_keeps_gaps_out():
    fs_in, fs_out = 200.0, 25.0
    t = np.arange(0, 10, 1 / fs_in)
    x = np.column_stack([np.sin(t), np.cos(t), t])
    x[400:430] = np.nan
    y = sync.resample_with_gaps(x, fs_in, fs_out)
    t_out = np.arange(len(y)) / fs_out
    gap = (t_out > 2.0 - 0.03) & (t_out < 2.145 + 0.03)
    assert np.isnan(y[gap]).all()
    good = ~np.isnan(y[:, 0]) & (t_out > 0.5) & (t_out < 9.5)
    npt.assert_array_less(np.abs(y[good, 0] - np.sin(t_out[good])), 0.001)








def test_sphere_fit_finds_a_centre():
    rng = np.random.default_rng(2)
    centre = np.array([0.2, -0.1, 1.1])
    d = rng.normal(size=(300, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    found, radii = joint_centres.sphere_fit([centre + 0.28 * d, centre + 0.15 * d[::-1]])
    npt.assert_allclose(found, centre, rtol=1e-05, atol=1e-09)
    npt.assert_allclose(radii, [0.28, 0.15], rtol=1e-05, atol=1e-08)


@pytest.fixture(scope="module")
def tracked(tmp_path_factory):
    """A reaching session: tracked TSV, optical BIDS file, the session."""
    from armtrack.io import bids

    root = tmp_path_factory.mktemp("val")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task("reaching", GEOMETRY, seed=9,
                                optical=OpticalSettings(clock_offset=0.27, lead=0.3))
    from armtrack.simulate import write_session

    written = write_session(root, "01", session)
    bids.write_participants(root, pd.DataFrame({"upper_arm_length": [GEOMETRY.upper_arm_length],
                                                "forearm_length": [GEOMETRY.forearm_length]},
                                               index=["01"]))
    out = root / "track.tsv"
    assert main(["track", str(written["imu"]), "--out", str(out), "--quiet"]) == 0
    return out, written["optical"], session


def test_validate_recovers_lag_and_agrees(tracked, tmp_path):
    out, optical, session = tracked
    result = validate(read_track_table(out), read_markers(optical))
    npt.assert_allclose(result.sync['lag_s'], 0.27, rtol=0, atol=0.01)
    pos = result.positions.set_index("Location")
    assert list(result.positions.columns) == ["Test", "Location", "Mean", "S.D.", "RMS",
                                              "Correlation", "p-Value"]
    assert pos.loc["Wrist", "RMS"] < 0.005 and pos.loc["Elbow", "RMS"] < 0.005
    assert pos.loc["Wrist", "Correlation"] > 0.99
    angles = result.angles.set_index("Quantity")
    assert angles.loc["elbow flexion", "RMS"] < 2.0
    # reaching repeats around a posture away from the start: cycles cut on the wrist path
    assert result.sync["cycles"] >= 2
    assert result.sync["cycle_signal"].startswith("wrist, working part")
    files = write_validation(result, tmp_path / "v")
    assert {"positions", "angles", "sync", "traces", "bland_altman", "cycles",
            "agreement"} <= set(files)
    agreement = pd.read_csv(tmp_path / "v" / "agreement.tsv", sep="\t")
    wrist = agreement[agreement.location == "wrist"]
    assert len(wrist) == 3 and (wrist.loa_low < wrist.bias).all() and (wrist.bias < wrist.loa_high).all()
    assert (agreement.n_cycles >= 2).all()
    assert json.loads((tmp_path / "v" / "sync.json").read_text())["lag_s"] == pytest.approx(
        result.sync["lag_s"])
    with pytest.raises(ArmtrackError, match="not overwritten"):
        write_validation(result, tmp_path / "v")
    # every file the validation writes counts, not only the first three; nothing is written
    from armtrack.reports.validation_files import validation_outputs

    assert {p.name for p in files.values()} == set(validation_outputs())
    for name in ("bland_altman.tsv", "error_over_time.png"):
        lone = tmp_path / f"only_{name}"
        lone.mkdir()
        (lone / name).write_text("kept")
        with pytest.raises(ArmtrackError, match=f"{name}: exists already"):
            write_validation(result, lone)
        assert [p.name for p in lone.iterdir()] == [name] and (lone / name).read_text() == "kept"


def test_validate_cli_direct_markers_and_bad_input(tracked, tmp_path, capsys):
    out, optical, _ = tracked
    code = main(["validate", str(out), str(optical), "--markers",
                 "wrist=wrist_centre,elbow=lateral_epicondyle,shoulder=acromion",
                 "--no-figures", "--out", str(tmp_path / "d")])
    assert code == 0
    table = pd.read_csv(tmp_path / "d" / "positions.tsv", sep="\t")
    assert list(table.Location) == ["Wrist", "Elbow", "Shoulder"]
    capsys.readouterr()
    code = main(["validate", str(out), str(optical), "--markers",
                 "wrist=WRJ,elbow=lateral_epicondyle,shoulder=acromion", "--out",
                 str(tmp_path / "e")])
    err = capsys.readouterr().err
    assert code == 2 and "no marker 'WRJ'" in err and "optical_motion.tsv" in err



@pytest.mark.parametrize("task", ["reaching", "rotation"])
def test_left_arm_validates_as_its_right_arm(task, tmp_path):
    """A left arm (the right arm's mirror image, markers mirrored in the lab) validates with
    the right arm's scores: the elbow centre is offset medially on its side and the forearm
    rotation read with the right arm's sign.  Read as a right arm (the epicondyle offset
    towards the wrong side, the rotation's sign flipped) it does not."""
    from armtrack.io.markers import from_recording
    from armtrack.io.track_table import write_track_sidecar
    from armtrack.io.tsv import write_array
    from armtrack.tracking.pipeline import TRACK_COLUMNS, track

    scores = {}
    for side in ("right", "left"):
        session = simulate_task(task, GEOMETRY, seed=6, side=side)
        result = track(session.imu, GEOMETRY.upper_arm_length, GEOMETRY.forearm_length)
        optical = from_recording(session.optical)
        scores[side] = validate(result, optical, test=task)
        if side == "left":
            wrong = validate(result, optical, test=task, side="right")
            # through files: the track table's sidecar names the arm
            table = tmp_path / "left_track.tsv"
            write_array(table, result.to_array(), TRACK_COLUMNS)
            write_track_sidecar(table, result.info.sidecar())
            from_file = validate(read_track_table(table), optical, test=task)
            # and as a user runs it: the CLI reads the arm from the table's sidecar
            optical_file = tmp_path / "sub-01_task-x_tracksys-optical_motion.tsv"
            bids.write_motion(optical_file, session.optical)
            for arm, folder in ((None, "cli"), ("right", "cli_right")):
                assert main(["validate", str(table), str(optical_file), "--no-figures",
                             "--test", task, "--out", str(tmp_path / folder),
                             *(["--arm", arm] if arm else [])]) == 0
            cli = {f: pd.read_csv(tmp_path / f / "positions.tsv", sep="\t")
                   for f in ("cli", "cli_right")}
    for frame in ("positions", "angles"):
        right, left = getattr(scores["right"], frame), getattr(scores["left"], frame)
        npt.assert_allclose(left.RMS, right.RMS, rtol=1e-6, atol=1e-9, err_msg=frame)
        npt.assert_allclose(getattr(from_file, frame).RMS, left.RMS, rtol=1e-3, atol=1e-6)
    elbow = {name: v.positions.set_index("Location").RMS["Elbow"]
             for name, v in (("left", scores["left"]), ("wrong", wrong))}
    assert elbow["wrong"] > elbow["left"] + 0.01  # m: the 3-cm offset the wrong way
    # the files hold 0.1 mm
    npt.assert_allclose(cli["cli"].RMS, from_file.positions.RMS, rtol=0, atol=6e-5)
    npt.assert_allclose(cli["cli_right"].RMS, wrong.positions.RMS, rtol=1e-3, atol=6e-5)
    if task == "rotation":
        rotation = {name: v.angles.set_index("Quantity").RMS["forearm rotation"]
                    for name, v in (("left", scores["left"]), ("wrong", wrong))}
        assert rotation["wrong"] > 5 * rotation["left"]

def test_short_reference_warns_and_disjoint_fails(tracked):
    out, optical, session = tracked
    from armtrack.io.markers import from_recording

    table = from_recording(session.optical)
    short = markers.MarkerTable(table.sampling_frequency,
                                {k: v[: int(0.7 * len(v))] for k, v in table.positions.items()},
                                "short.c3d")
    with pytest.warns(ArmtrackWarning, match="ends before"):
        result = validate(read_track_table(out), short)
    assert result.sync["samples_compared"] < 0.75 * len(result.time)
    shifted = markers.MarkerTable(table.sampling_frequency,
                                  {k: np.vstack([np.full((2000, 3), np.nan), v])
                                   for k, v in table.positions.items()}, "late.c3d")
    with pytest.raises(ArmtrackError):
        validate(read_track_table(out), shifted, max_lag=2.0)


@pytest.mark.parametrize("shape,radius_error", [("circle", 0.0), ("circle", 0.01),
                                               ("rectangle", 0.0)])
def test_designed_path_against_template(shape, radius_error):
    fs = 25.0
    rng = np.random.default_rng(3)
    outline = designed_paths.template(shape, points=100)
    if shape == "circle":
        outline *= (designed_paths.CIRCLE_RADIUS + radius_error) / designed_paths.CIRCLE_RADIUS
    laps = np.tile(outline, (12, 1))
    path2d = laps @ Rotation.from_euler("z", 30, degrees=True).as_matrix()[:2, :2].T + [0.4, 0.1]
    wrist = np.column_stack([path2d, np.full(len(path2d), -0.3)])
    wrist = wrist @ Rotation.from_euler("x", 12, degrees=True).as_matrix().T  # tilted desk
    wrist += 0.0005 * rng.normal(size=wrist.shape)
    result = designed_paths.analyse(wrist, fs, shape)
    assert result.cycles >= 10
    if radius_error:
        assert 0.004 < result.table["RMS"] < 0.01
    else:
        assert result.table["RMS"] < 0.0008 and result.table["Correlation"] > 0.999




@pytest.mark.parametrize("without", [None, "upper_arm_wand"])
def test_a_reference_of_the_models_markers_alone_validates_as_the_whole(without):
    """What the CLI keeps of a reference (``joint_centres.marker_labels``: a lab's set may
    have dozens more) is all validation reads: the scores are those of the whole table,
    also where the trunk's lateral axis falls back to C7 (no upper-arm wand)."""
    from armtrack.tracking.pipeline import track

    session = simulate_task("rotation", GEOMETRY, seed=3, duration=20.0)
    result = track(session.imu, GEOMETRY.upper_arm_length, GEOMETRY.forearm_length)
    whole = markers.from_recording(session.optical)
    whole.positions.pop(without, None)
    kept = joint_centres.marker_labels()
    assert kept < set(whole.labels) | {"upper_arm_wand"}  # T5 and trapezius are not read
    reduced = markers.MarkerTable(whole.sampling_frequency,
                                  {k: v for k, v in whole.positions.items() if k in kept},
                                  whole.source)
    scores = validate(result, whole, test="rotation"), validate(result, reduced, test="rotation")
    for frame in ("positions", "angles", "agreement"):
        pd.testing.assert_frame_equal(getattr(scores[1], frame), getattr(scores[0], frame))
    assert joint_centres.marker_labels(direct={"wrist": "W", "elbow": "E", "shoulder": "S"}) \
        == {"W", "E", "S"}


def test_validate_against_a_labs_c3d_names_the_markers_it_holds(tracked, tmp_path, capsys):
    """A lab's C3D whose labels are not the model's: one line, exit 2, that lists the
    file's markers (the reader keeps only the model's, so it used to say it had none)."""
    c3d = shared("human-motion", "kinematics_racing_full.c3d")
    out, _, _ = tracked
    code = main(["validate", str(out), str(c3d), "--no-figures", "--out", str(tmp_path / "d")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "kinematics_racing_full.c3d: no marker 'chair_top' (the file holds 46:" in err
    assert "RadialStyloidR" in err and "--labels landmark=LABEL" in err
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize("window", ["0", "10"])
def test_direct_markers_take_a_midpoint(tracked, tmp_path, window):
    """``--markers wrist=A+B``: the joint centre midway between two markers (a lab's
    styloids), whole and in windows: the same tables as the centre's own marker."""
    out, optical, _ = tracked
    recording = bids.read_motion(optical)
    centre = recording.points["wrist_centre"].pos
    # a radial and an ulnar styloid 3 cm either side of the centre, turning with time
    t = np.arange(len(centre))[:, None] / recording.sampling_frequency
    across = 0.03 * np.hstack([np.cos(t), np.sin(t), 0.2 * np.ones_like(t)])
    across[100:140] = np.nan  # occluded frames stay missing in the midpoint
    for name, sign in (("radial_styloid", 1.0), ("ulnar_styloid", -1.0)):
        recording.points[name] = bids.TrackedPoint(name, pos=centre + sign * across)
    styloids = tmp_path / "lab" / optical.name
    bids.write_motion(styloids, recording)
    tables = {}
    for label, reference, wrist in (("centre", optical, "wrist_centre"),
                                    ("midpoint", styloids, "radial_styloid+ulnar_styloid")):
        folder = tmp_path / label
        code = main(["validate", str(out), str(reference), "--markers",
                     f"wrist={wrist},elbow=lateral_epicondyle,shoulder=acromion",
                     "--window", window, "--no-figures", "--quiet", "--out", str(folder)])
        assert code == 0
        tables[label] = pd.read_csv(folder / "positions.tsv", sep="\t")
    # the midpoint is the centre but where the styloids were occluded
    # (the 40 frames go from every joint's comparison: the shoulder's RMS moves by 1e-4 cm)
    npt.assert_allclose(tables["midpoint"].RMS, tables["centre"].RMS, rtol=0, atol=5e-4)
    assert list(tables["midpoint"].Location) == ["Wrist", "Elbow", "Shoulder"]


def test_direct_centre_is_the_mean_of_its_markers():
    a = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [np.nan, 0.0, 0.0]])
    b = np.array([[2.0, 0.0, 0.0], [3.0, 2.0, 1.0], [1.0, 1.0, 1.0]])
    held = {"A": a, "B": b}
    npt.assert_array_equal(joint_centres.direct_centre("A", held.__getitem__), a)
    npt.assert_allclose(joint_centres.direct_centre("A + B", held.__getitem__),
                        [[1.0, 0.0, 0.0], [2.0, 2.0, 2.0], [np.nan] * 3])
    assert joint_centres.marker_labels(direct={"wrist": "A+B", "elbow": "C",
                                               "shoulder": "D"}) == {"A", "B", "C", "D"}
    with pytest.raises(ArmtrackError, match=r"--markers: wrist=A\+ names an empty label"):
        joint_centres.check_direct({"wrist": "A+", "elbow": "C", "shoulder": "D"}, "f.c3d")


@pytest.mark.parametrize("side", ["right", "left"])
def test_direct_isb_angles_are_the_truth_of_the_same_markers(side):
    """A lab's ISB markers (the racing capture's acromion, epicondyles and styloids) in
    ``--markers`` pairs: the elbow flexion and forearm rotation validation reads from them
    are those the simulator's truth gives of the same markers
    (:mod:`armtrack.simulate.from_markers`, its own segment frames on its own time grid),
    the markers low-passed alike; a left arm as the capture's mirror image."""
    from armtrack.core.signals import lowpass
    from armtrack.simulate import from_markers

    table = read_markers(shared("human-motion", "kinematics_racing_full.c3d"))
    if side == "left":  # the lab's x negated: the right arm's labels name a left arm's
        table = markers.mirror_markers(table, 0)
    names = from_markers.landmark_labels("right")
    fs = table.sampling_frequency
    smooth = markers.MarkerTable(fs, {label: lowpass(table.positions[label], fs,
                                                     from_markers.MARKER_LOWPASS_HZ)
                                      for label in names.values()}, table.source)
    direct = {"wrist": f"{names['radial_styloid']}+{names['ulnar_styloid']}",
              "elbow": f"{names['lateral_epicondyle']}+{names['medial_epicondyle']}",
              "shoulder": names["acromion"]}
    centres = joint_centres.joint_centres(smooth, direct=direct, side=side)
    ours = joint_centres.direct_marker_angles(smooth, centres, direct, start=10, side=side)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        truth = from_markers.simulate_from_markers(table, side=side, labels=names, noise=0.0,
                                                   seed=0).truth
    # the capture's clock on the session's, through its still start and ease-in (the
    # movement's own clock runs from EASE / 2 of it on)
    tau = np.arange(table.n_frames) / fs
    moving = (tau > 1.0) & (tau < tau[-1] - 1.0)
    at = tau[moving] + from_markers.START_STILL + 0.5 * from_markers.EASE
    for key in ("elbow_flexion", "forearm_rotation"):
        difference = (np.rad2deg(ours[key][moving]) - np.interp(at, truth.time, truth[key]))
        # the two refer rotation to different start poses: a constant apart
        assert np.ptp(np.rad2deg(ours[key][moving])) > 30.0  # a real range, not a constant
        npt.assert_allclose(difference - difference.mean(), 0.0, rtol=0, atol=0.4)
        assert difference.std() < 0.12


def test_direct_isb_pairs_validate_angles_whole_and_in_windows(tracked, tmp_path):
    """Epicondyle and styloid pairs made from the simulator's markers about the model's
    joint centres: ``--markers`` with pairs compares flexion and forearm rotation too, the
    same whole and in windows, and near the model's (its wands' angle; that the pairs'
    swing-twist is the truth's is tested on the racing capture above)."""
    out, optical, _ = tracked
    recording = bids.read_motion(optical)
    table = read_markers(optical)
    model = joint_centres.joint_centres(table, start=int(2.0 * table.sampling_frequency))
    pos = {name: point.pos for name, point in recording.points.items()}
    lateral = pos["lateral_epicondyle"]
    pos["medial_epicondyle"] = 2.0 * model.elbow - lateral
    fore = model.wrist - model.elbow
    fore /= np.linalg.norm(fore, axis=1, keepdims=True)
    wand = pos["forearm_wand"] - 0.5 * (model.elbow + model.wrist)
    across = wand - np.sum(wand * fore, axis=1, keepdims=True) * fore
    across *= 0.03 / np.linalg.norm(across, axis=1, keepdims=True)
    pos["radial_styloid"], pos["ulnar_styloid"] = model.wrist + across, model.wrist - across
    # the model's humeral head, not its acromion: the upper arm's line as the model's
    pos["humeral_head"] = model.shoulder
    for name in ("medial_epicondyle", "radial_styloid", "ulnar_styloid", "humeral_head"):
        recording.points[name] = bids.TrackedPoint(name, pos=pos[name])
    isb = tmp_path / "lab" / optical.name
    bids.write_motion(isb, recording)
    pairs = ("wrist=radial_styloid+ulnar_styloid,"
             "elbow=lateral_epicondyle+medial_epicondyle,shoulder=humeral_head")
    angles = {}
    for label, options in (("whole", ["--markers", pairs, "--window", "0"]),
                           ("windows", ["--markers", pairs, "--window", "10"]),
                           ("model", [])):
        folder = tmp_path / label
        assert main(["validate", str(out), str(isb), *options, "--no-figures", "--quiet",
                     "--out", str(folder)]) == 0
        angles[label] = pd.read_csv(folder / "angles.tsv", sep="\t").set_index("Quantity")
    assert set(angles["whole"].index) == {"elbow flexion", "forearm rotation"}
    npt.assert_allclose(angles["windows"].RMS, angles["whole"].RMS, rtol=0, atol=1e-3)
    # the same centres: the same flexion; the rotation to within what the constructed
    # epicondyle line costs (it follows the model's flexion axis, which the model finds
    # frame by frame, not fixed in the upper arm: about 2 deg of mean against the truth)
    model = angles["model"].loc[angles["whole"].index]
    npt.assert_allclose(angles["whole"].RMS["elbow flexion"], model.RMS["elbow flexion"],
                        rtol=0, atol=1e-3)
    npt.assert_allclose(angles["whole"].RMS["forearm rotation"], model.RMS["forearm rotation"],
                        rtol=0, atol=0.3)
