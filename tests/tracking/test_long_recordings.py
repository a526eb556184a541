"""Long recordings tracked in windows equal the same recordings tracked whole."""

import copy
import json
import warnings

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from armtrack.cli import main
from armtrack.io import bids
from armtrack.simulate.realism import Realism
from armtrack.simulate.session import simulate_task
from armtrack.tracking import long_recordings, pipeline, shoulder
from armtrack.tracking.imu_checks import ImuChecks

FS = 25.0
LENGTHS = (0.3, 0.26)
#: the issue's tolerances: 0.1 mm and 0.01 deg
POSITION_TOLERANCE = 1e-4
ANGLE_TOLERANCE = np.deg2rad(0.01)
#: windows of 100 s (with the default margins): a 6-min recording needs four
WINDOW = 100.0


def _session(seed=5, duration=360.0, magnetometer=True, task="reaching", side="right",
             fs=FS):
    session = simulate_task(task, fs=fs, seed=seed, duration=duration, optical=False,
                            realism=Realism.realistic(), side=side)
    if not magnetometer:
        for point in session.imu.points.values():
            point.mag = None
    return session.imu


def _chunks(recording, rows):
    """The recording as consecutive chunks of ``rows`` samples, as bids.iter_motion gives."""
    for first in range(0, recording.n_samples, rows):
        chunk = copy.copy(recording)
        chunk.points = {
            name: bids.TrackedPoint(name, **{
                kind: None if getattr(p, kind) is None else getattr(p, kind)[first:first + rows]
                for kind in ("acc", "gyr", "mag", "delta_q", "delta_v")})
            for name, p in recording.points.items()}
        yield chunk


def _windowed(recording, rows=1000, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parts = list(long_recordings.track_windows(_chunks(recording, rows), *LENGTHS,
                                                   window=WINDOW, **options))
    return {field: np.concatenate([getattr(p, field) for p in parts])
            for field in ("time", "wrist", "elbow", "shoulder", "elbow_flexion",
                          "forearm_rotation", "shoulder_angles", "interpolated")}, parts


def _whole(recording, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return pipeline.track(recording, *LENGTHS, **options)


def _assert_equal(windowed, whole):
    assert_array_equal(windowed["time"], whole.time)
    assert_array_equal(windowed["interpolated"], whole.interpolated)
    for joint in ("wrist", "elbow", "shoulder"):
        assert_array_equal(np.isnan(windowed[joint]), np.isnan(getattr(whole, joint)))
        assert_allclose(windowed[joint], getattr(whole, joint), atol=POSITION_TOLERANCE,
                        equal_nan=True, err_msg=joint)
    for angle in ("elbow_flexion", "forearm_rotation", "shoulder_angles"):
        assert_allclose(windowed[angle], getattr(whole, angle), atol=ANGLE_TOLERANCE,
                        equal_nan=True, err_msg=angle)


@pytest.fixture(scope="module")
def recording():
    return _session()


@pytest.mark.parametrize("method", ["armtrack", "vqf"])
def test_windows_equal_whole_recording(recording, method):
    windowed, parts = _windowed(recording, method=method)
    assert sum(p.info.method == method for p in parts) == len(parts)
    assert len(parts) == 4, "the recording must need several windows"
    whole = _whole(recording, method=method)
    _assert_equal(windowed, whole)
    # the static start's gyroscope biases (armtrack only), taken off alike
    assert set(whole.info.gyro_bias) == ({"upper_arm", "forearm"} if method == "armtrack"
                                         else set())
    for name, bias in whole.info.gyro_bias.items():
        assert_array_equal(parts[-1].info.gyro_bias[name], bias, err_msg=name)


@pytest.mark.parametrize("task, seed, expect_fallback", [
    ("shrugging", 1, False),   # continuous shrugs: no rest ties the smoother down locally
    ("reaching", 2, True),     # an implausible path, re-solved with the tight prior
    ("rotation", 1, False),    # the pronation axis fitted over 240 s, more than two windows
    ("circle", 0, False),      # the upper-arm skin's lag found, the upper arm turned by it
])
def test_windows_equal_whole_recording_hard_cases(task, seed, expect_fallback, monkeypatch):
    if expect_fallback:  # any path beyond 5 mm is implausible: the re-solve runs both ways
        monkeypatch.setattr(shoulder, "MAX_PLAUSIBLE_EXCURSION", 0.005)
    recording = _session(seed=seed, task=task)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        whole = pipeline.track(recording, *LENGTHS)
    assert any("implausible" in str(w.message) for w in caught) == expect_fallback
    windowed, parts = _windowed(recording)
    _assert_equal(windowed, whole)
    # continuous shrugs: the shoulder rhythm carries the path, windowed as whole
    assert [f.mode for f in parts[-1].info.shoulder_fits] == [
        f.mode for f in whole.info.shoulder_fits]
    assert (whole.info.shoulder_fits[0].mode == "rhythm") == (task == "shrugging")
    assert_allclose(parts[-1].info.shoulder_fits[0].fit, whole.info.shoulder_fits[0].fit,
                    rtol=1e-9)
    assert parts[-1].info.alignment == whole.info.alignment
    # the carrying angle's oblique hinge refuses the flexion axis; the forearm's rotation
    # shows its pronation axis
    assert (whole.info.alignment == pipeline.PRONATION_ALIGNMENT) == (task == "rotation")
    skin_twist = 0.0 if whole.info.elbow_axes is None else whole.info.elbow_axes.skin_twist
    assert (skin_twist != 0.0) == (task == "circle")
    if whole.info.elbow_axes is not None:  # to the least-squares fit's stopping tolerance
        assert_allclose(parts[-1].info.elbow_axes.skin_twist, skin_twist, rtol=1e-7)
        assert_allclose(parts[-1].info.elbow_axes.pronation_axis,
                        whole.info.elbow_axes.pronation_axis, rtol=0, atol=1e-7)
    assert_allclose(parts[-1].info.shoulder_rhythm_fit, whole.info.shoulder_rhythm_fit,
                    rtol=1e-9)


def test_windows_equal_whole_recording_left_arm():
    """A left arm (named by its sidecar) is tracked in windows as whole, and says so."""
    recording = _session(seed=5, duration=240.0, side="left")
    windowed, parts = _windowed(recording)
    assert {p.info.side for p in parts} == {"left"}
    whole = _whole(recording)
    assert whole.info.side == "left"
    _assert_equal(windowed, whole)


def test_windows_equal_whole_recording_6d():
    """Without magnetometers: the forearm's relative heading, found on the stored
    orientations and turned there, as whole-recording tracking finds it."""
    recording = _session(seed=5, duration=300.0, magnetometer=False)
    windowed, parts = _windowed(recording, rows=777)
    whole = _whole(recording)
    _assert_equal(windowed, whole)
    found = whole.info.relative_headings[0]
    assert found.anchored and len(found.headings) > 20  # windows every 10 s
    assert_allclose(parts[-1].info.relative_headings[0].headings, found.headings, atol=1e-9)
    heading = np.concatenate([p.info.heading_correction for p in parts])
    assert_allclose(heading, whole.info.heading_correction, atol=1e-9)


def test_gaps_short_and_long(recording):
    """A short gap across a chunk boundary is interpolated, a long one splits the
    recording, in windows as whole."""
    gappy = copy.deepcopy(recording)
    forearm = gappy.points["forearm"]
    forearm.acc[998:1002] = np.nan           # 0.16 s across the 1000-row chunk boundary
    forearm.gyr[5000:5030] = np.nan          # 1.2 s: a long gap
    windowed, _ = _windowed(gappy)
    whole = _whole(gappy)
    assert whole.interpolated[998:1002].all() and np.isnan(whole.wrist[5000:5030]).all()
    _assert_equal(windowed, whole)


@pytest.mark.parametrize("task, seed, mode, fs", [("shrugging", 1, "rhythm", 100.0),
                                                  ("reaching", 5, "held still", 100.0),
                                                  ("shrugging", 1, "rhythm", 150.0)])
def test_windows_equal_whole_recording_above_75_hz(task, seed, mode, fs):
    """At 100 Hz the shoulder smoother takes every second row, at 150 Hz every third
    (:mod:`armtrack.tracking.smoother_rate`): in windows as whole, also in a stretch after a
    long gap that starts off that grid (its smoother rows start there).  At 150 Hz the
    realistic field's rejection runs in the chunked VQF too."""
    recording = _session(seed=seed, task=task, duration=240.0, fs=fs)
    # 130 rows, a long gap at either rate: the next stretch starts at row 9131
    recording.points["forearm"].gyr[9001:9131] = np.nan
    windowed, parts = _windowed(recording, rows=4000)
    whole = _whole(recording)
    assert len(parts) >= 4, "the recording must need several windows"
    assert len(whole.info.shoulder_fits) == 2, "the long gap splits the recording"
    assert whole.info.shoulder_fits[0].mode == mode
    assert [f.mode for f in parts[-1].info.shoulder_fits] == [
        f.mode for f in whole.info.shoulder_fits]
    _assert_equal(windowed, whole)


def test_refuses_methods_that_need_the_whole_recording(recording):
    with pytest.raises(Exception, match="tracks a recording whole"):
        next(long_recordings.track_windows(_chunks(recording, 1000), *LENGTHS,
                                           method="zhou2008"))


def _check_messages(chunks) -> list[str]:
    """The warnings :class:`ImuChecks` gives for a recording fed as ``chunks``, sorted."""
    checks = ImuChecks()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for chunk in chunks:
            checks.update(chunk)
        checks.finish()
    return sorted(str(w.message) for w in caught)


@pytest.mark.parametrize("rows", [500, 4096])
def test_checks_in_chunks_equal_whole(recording, rows):
    """Saturation found over the whole recording is found chunk by chunk."""
    clipped = copy.deepcopy(recording)
    gyr = clipped.points["upper_arm"].gyr
    gyr[:, 1] = np.minimum(gyr[:, 1], np.quantile(gyr[:, 1], 0.99))
    found = _check_messages([clipped])
    assert any("saturated" in m for m in found)
    assert _check_messages(_chunks(clipped, rows)) == found


def test_the_swap_check_reads_chunks_as_the_whole():
    """Sensors swapped on a forearm rotation test: the rate ratio summed chunk by chunk
    (the static start left out of the first) warns as the whole recording does."""
    swapped = _session(task="rotation", duration=30.0)
    upper, fore = swapped.points["upper_arm"], swapped.points["forearm"]
    upper.gyr, fore.gyr = fore.gyr.copy(), upper.gyr.copy()
    found = _check_messages([swapped])
    assert sum("may be swapped" in m for m in found) == 1
    assert _check_messages(_chunks(swapped, 37)) == found


def test_iter_motion_reads_what_read_motion_reads(tmp_path, recording):
    path = bids.motion_path(tmp_path, "01", "long", "imu")
    bids.write_motion(path, recording)
    whole = bids.read_motion(path)
    chunks = list(bids.iter_motion(path, 2000))
    assert [c.n_samples for c in chunks[:-1]] == [2000] * (len(chunks) - 1)
    assert bids.count_rows(path) == whole.n_samples
    for name, point in whole.points.items():
        assert_array_equal(np.concatenate([c.points[name].gyr for c in chunks]), point.gyr)


def _cli(*args):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return main([str(a) for a in args])


def test_cli_track_in_windows(tmp_path, recording, capsys):
    path = bids.motion_path(tmp_path, "01", "long", "imu")
    bids.write_motion(path, recording)
    common = ["--upper-arm-length", LENGTHS[0], "--forearm-length", LENGTHS[1], "--quiet"]
    assert _cli("track", path, "--out", tmp_path / "whole.tsv", "--window", 0, *common) == 0
    assert _cli("track", path, "--out", tmp_path / "windows.tsv", "--window", WINDOW,
                *common) == 0
    whole = pd.read_csv(tmp_path / "whole.tsv", sep="\t")
    windows = pd.read_csv(tmp_path / "windows.tsv", sep="\t")
    assert list(windows.columns) == list(whole.columns) and len(windows) == len(whole)
    positions = [c for c in whole.columns if c.endswith(("_x", "_y", "_z"))]
    assert_allclose(windows[positions], whole[positions], atol=POSITION_TOLERANCE + 1e-6)
    assert not (tmp_path / "windows.tsv.partial").exists()
    # repetitions are cut only in a recording tracked whole, and the sidecar says so
    repetitions = json.loads((tmp_path / "windows.json").read_text())["Repetitions"]
    assert repetitions["Count"] == 0 and "tracked in windows" in repetitions["Why"]
    assert not (tmp_path / "windows_repetitions.tsv").exists()
    capsys.readouterr()
    assert _cli("track", path, "--out", tmp_path / "on.tsv", "--window", WINDOW,
                "--repetitions", "on", *common) == 2
    assert "--repetitions on: a recording tracked in windows" in capsys.readouterr().err
    assert not (tmp_path / "on.tsv").exists()
    assert _cli("track", path, "--out", tmp_path / "other.tsv", "--window", 3, *common) == 2
    assert "at least 10 s" in capsys.readouterr().err
    assert not (tmp_path / "other.tsv").exists()


@pytest.mark.parametrize("method", ["vqf", "vqf6d"])
def test_cli_orientation_in_chunks(tmp_path, recording, method):
    path = bids.motion_path(tmp_path, "01", "long", "imu")
    bids.write_motion(path, recording)
    common = ["--point", "forearm", "--method", method, "--quiet"]
    assert _cli("orientation", path, "--out", tmp_path / "whole.tsv", *common) == 0
    assert _cli("orientation", path, "--out", tmp_path / "chunks.tsv", "--chunked",
                *common) == 0
    whole = pd.read_csv(tmp_path / "whole.tsv", sep="\t").to_numpy()
    chunks = pd.read_csv(tmp_path / "chunks.tsv", sep="\t").to_numpy()
    assert chunks.shape == whole.shape
    assert_array_equal(chunks[:, 0], whole[:, 0])
    # the same rotation (a quaternion and its negative alike), to the 1e-9 written
    same_sign = np.sign(np.sum(chunks[:, 1:] * whole[:, 1:], axis=1))[:, None]
    assert_allclose(chunks[:, 1:] * same_sign, whole[:, 1:], atol=1e-8)


@pytest.mark.parametrize("gaps", [False, True])
def test_windows_with_an_orientation_worker_are_the_same_rows(recording, gaps):
    from armtrack.tracking.orientation_worker import OrientationWorker

    if gaps:  # several stretches: the worker filters each on its own, as here
        recording = copy.deepcopy(recording)
        recording.points["forearm"].gyr[5000:5030] = np.nan
    alone, _ = _windowed(recording)
    with OrientationWorker() as worker:
        shared, _ = _windowed(recording, orientation_worker=worker)
        assert worker.alive
    for field, values in alone.items():
        assert_array_equal(shared[field], values, err_msg=field)


def test_windows_go_on_without_a_worker_that_fails(recording, tmp_path):
    from armtrack.tracking.orientation_worker import OrientationWorker

    alone, _ = _windowed(recording)
    with OrientationWorker() as worker:
        send = worker.send_stored

        def send_then_die(*args, **kwargs):  # the worker dies with the work in hand
            sent = send(*args, **kwargs)
            worker._process.kill()
            return sent

        worker.send_stored = send_then_die
        shared, _ = _windowed(recording, orientation_worker=worker, directory=tmp_path)
        assert not worker.alive
    for field, values in alone.items():
        assert_array_equal(shared[field], values, err_msg=field)
    assert not list(tmp_path.iterdir())  # the shared files are removed
