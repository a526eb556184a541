"""Validation in windows (``armtrack.validation.long_validation``) against validation of the
whole recordings: the same tables, on recordings long enough for several windows."""

from __future__ import annotations

import warnings

import numpy as np
import numpy.testing as npt
import pandas as pd
import pytest

from armtrack.cli import main
from armtrack.core.errors import ArmtrackError
from armtrack.core.geometry import RigidSums, rigid_transform
from armtrack.io import bids
from armtrack.io.markers import read_markers
from armtrack.io.track_table import iter_track_table, read_track_table, write_track_sidecar
from armtrack.io.tsv import write_array
from armtrack.simulate.session import simulate_task
from armtrack.tracking.pipeline import TRACK_COLUMNS, track
from armtrack.validation import sync
from armtrack.validation.long_validation import validate_in_windows
from armtrack.validation.validate import validate

pytestmark = pytest.mark.filterwarnings("ignore:Mean of empty slice")

TABLES = ("positions", "angles", "cycles", "bland_altman", "agreement", "cycle_differences",
          "ranges")


def _recordings(folder, task, seed, side="right", gaps=False):
    """A minute of ``task`` at 100 Hz: its track table and its 200-Hz optical file, with
    occlusions across window boundaries (one longer than a window) where ``gaps``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task(task, fs=100.0, seed=seed, duration=60.0, side=side)
        result = track(session.imu, 0.3, 0.26)
    table = folder / f"sub-01_task-{task}_track.tsv"
    write_array(table, result.to_array(), TRACK_COLUMNS)
    write_track_sidecar(table, result.info.sidecar())
    if gaps:
        rng = np.random.default_rng(seed)
        points = session.optical.points
        for name in ("wrist_centre", "lateral_epicondyle", "forearm_wand"):
            pos = points[name].pos
            pos[rng.random(len(pos)) < 0.01] = np.nan
            pos[1990:2030] = np.nan  # across the first window's end (10 s at 200 Hz)
        points["wrist_centre"].pos[5000:7500] = np.nan  # longer than a window
    optical = bids.motion_path(folder / "optical", "01", task, "optical")
    bids.write_motion(optical, session.optical)
    return table, optical


def _assert_same_tables(whole, windowed):
    for name in TABLES:
        expected, found = getattr(whole, name), getattr(windowed, name)
        assert list(found.columns) == list(expected.columns), name
        assert len(found) == len(expected), name
        numbers = expected.select_dtypes("number").columns
        npt.assert_array_equal(found.drop(columns=numbers).to_numpy(),
                               expected.drop(columns=numbers).to_numpy(), err_msg=name)
        # equal to rounding: 1e-9 of a metre or a degree
        npt.assert_allclose(found[numbers].to_numpy(float), expected[numbers].to_numpy(float),
                            rtol=1e-7, atol=1e-9, err_msg=name)
    for key in ("signal", "cycles", "cycle_signal", "samples_compared", "joint_centres"):
        assert windowed.sync[key] == whole.sync[key], key
    npt.assert_allclose(windowed.sync["lag_s"], whole.sync["lag_s"], rtol=0, atol=1e-9)


@pytest.mark.parametrize("task, seed, side, options", [
    ("reaching", 0, "right", {}),                          # cycles on the working part
    ("rotation", 1, "left", {}),                           # the wands' angle, a left arm
    ("shrugging", 2, "right", {}),                         # the lag from the wrist's speed
    ("reaching", 3, "right", {"shoulder_centre": "functional"}),
    ("reaching", 4, "right", {"direct": {"wrist": "wrist_centre",
                                         "elbow": "lateral_epicondyle",
                                         "shoulder": "acromion"}}),
])
def test_windows_give_the_whole_recordings_tables(task, seed, side, options, tmp_path):
    table, optical = _recordings(tmp_path, task, seed, side, gaps=True)
    whole = validate(read_track_table(table), read_markers(optical), **options)
    windowed = validate_in_windows(table, optical, window=10.0, **options)
    assert windowed.sync["windows_s"] == 10.0
    _assert_same_tables(whole, windowed)
    if task == "shrugging":
        assert whole.sync["signal"] == "wrist_speed"


@pytest.mark.parametrize("kind", ["c3d", "trc"])
def test_windows_read_other_optical_files_a_block_at_a_time(kind, tmp_path, monkeypatch):
    """A C3D or TRC reference (what most systems export) read in blocks of 1000 frames, not
    whole, gives the tables of the whole file."""
    import armtrack.io.markers as markers
    from armtrack.validation import long_validation

    table, optical = _recordings(tmp_path, "reaching", 6, gaps=True)
    write = markers.write_c3d if kind == "c3d" else markers.write_trc
    path = write(tmp_path / f"reaching.{kind}", read_markers(optical))
    reference = read_markers(path)
    whole = validate(read_track_table(table), reference)
    monkeypatch.setattr(long_validation, "READ_ROWS", 1000)
    blocks = []
    original = markers.iter_markers

    def counted(*args, **kwargs):
        for block in original(*args, **kwargs):
            blocks.append(block.n_frames)
            yield block

    monkeypatch.setattr(markers, "iter_markers", counted)
    windowed = validate_in_windows(table, path, window=10.0)
    assert max(blocks) == 1000 and sum(blocks) == reference.n_frames > 10_000
    _assert_same_tables(whole, windowed)


def test_cli_windows_a_long_trc_by_default(tmp_path, monkeypatch):
    """Beyond WHOLE_RECORDING_DURATION of frames (its header says so) a TRC reference is
    validated in windows without being asked."""
    import json

    from armtrack.io.markers import write_trc
    from armtrack.validation import long_validation

    table, optical = _recordings(tmp_path, "reaching", 7)
    trc = write_trc(tmp_path / "reaching.trc", read_markers(optical))
    monkeypatch.setattr(long_validation, "WHOLE_RECORDING_DURATION", 30.0)
    assert main(["validate", str(table), str(trc), "--quiet", "--no-figures",
                 "--out", str(tmp_path / "v")]) == 0
    sync = json.loads((tmp_path / "v" / "sync.json").read_text())
    assert sync["windows_s"] == long_validation.WINDOW_DURATION


def test_cli_validates_in_windows_with_the_same_files(tmp_path, capsys):
    table, optical = _recordings(tmp_path, "reaching", 5)
    outputs = {}
    for window in ("0", "10"):
        out = tmp_path / f"v{window}"
        assert main(["validate", str(table), str(optical), "--window", window, "--quiet",
                     "--out", str(out)]) == 0
        outputs[window] = {f.name: f for f in out.iterdir()}
    assert set(outputs["10"]) == set(outputs["0"])
    assert {"traces.png", "agreement.tsv", "cycles.tsv"} <= set(outputs["10"])
    for name in ("positions.tsv", "angles.tsv", "bland_altman.tsv", "agreement.tsv"):
        whole = pd.read_csv(outputs["0"][name], sep="\t")
        windowed = pd.read_csv(outputs["10"][name], sep="\t")
        numbers = whole.select_dtypes("number").columns
        # as written: 0.1 mm and 0.001 deg are the files' last digits
        npt.assert_allclose(windowed[numbers].to_numpy(float), whole[numbers].to_numpy(float),
                            rtol=1e-6, atol=1e-4, err_msg=name)
    capsys.readouterr()
    assert main(["validate", str(table), str(optical), "--window", "5",
                 "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    assert "--window 5" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("optical_fs, imu_fs, lag", [
    (200.0, 100.0, 0.35), (120.0, 100.0, -0.4), (200.0, 25.0, 1.01), (60.0, 100.0, 0.2),
])
def test_resampling_in_windows_equals_the_whole(optical_fs, imu_fs, lag):
    rng = np.random.default_rng(int(optical_fs))
    frames = 20_000
    x = np.cumsum(rng.normal(size=(frames, 3)), axis=0) * 0.01
    x[rng.random(frames) < 0.01] = np.nan
    x[:30] = x[-50:] = x[5000:5600] = x[9990:10020] = np.nan  # ends, long gaps
    n = int(frames / optical_fs * imu_fs) + 37
    expected = sync.on_imu_clock(x, optical_fs, lag, imu_fs, n)
    valid = np.all(np.isfinite(x), axis=1)
    found = np.full((n, 3), -1.0)
    for rows, values in sync.on_imu_clock_in_windows(lambda r: x[r], valid, optical_fs, lag,
                                                     imu_fs, n, 777):
        found[rows] = values
    npt.assert_array_equal(np.isnan(found), np.isnan(expected))
    npt.assert_allclose(found, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("block", [64, 1000])
def test_lag_correlations_in_blocks(block, monkeypatch):
    rng = np.random.default_rng(block)
    t = np.arange(5000)
    x = np.sin(t / 37.0) + 0.1 * rng.normal(size=len(t))
    a, b = x[:3000] - x[:3000].mean(), x[40:4000].copy()
    b[rng.random(len(b)) < 0.1] = np.nan
    lags = np.arange(-300, 301)
    expected = sync.lag_correlations(a, b, lags)  # one block
    monkeypatch.setattr(sync, "LAG_BLOCK", block)
    found = sync.lag_correlations(a, b, lags)
    npt.assert_array_equal(np.isfinite(found), np.isfinite(expected))
    npt.assert_allclose(found[np.isfinite(found)], expected[np.isfinite(expected)], rtol=0,
                        atol=1e-12)


def test_rigid_transform_from_sums_equals_the_whole():
    rng = np.random.default_rng(0)
    source = rng.normal(size=(1000, 3)) + 5.0
    angle = 1.1
    rotation = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0],
                         [0, 0, 1]])
    target = source @ rotation.T + [1.0, 2.0, 3.0] + 0.01 * rng.normal(size=source.shape)
    target[5] = np.nan
    sums = RigidSums()
    for first in range(0, 1000, 77):
        sums.add(source[first:first + 77], target[first:first + 77])
    for found, expected in zip(sums.transform(), rigid_transform(source, target), strict=True):
        npt.assert_allclose(found, expected, rtol=0, atol=1e-12)


def test_track_table_read_in_parts(tmp_path):
    table, _ = _recordings(tmp_path, "reaching", 0)
    whole = read_track_table(table)
    parts = list(iter_track_table(table, 1000))
    assert len(parts) == 6
    npt.assert_array_equal(np.concatenate([p.wrist for p in parts]), whole.wrist)
    text = table.read_text().splitlines()
    text[3000] = text[10]  # time goes back in the third part
    table.write_text("\n".join(text) + "\n")
    with pytest.raises(ArmtrackError, match="not strictly increasing"):
        list(iter_track_table(table, 1000))
    truncated = tmp_path / "truncated_track.tsv"
    truncated.write_text(table.read_text()[:100])  # the header and part of a row
    with pytest.raises(ArmtrackError, match="truncated_track.tsv.*not strictly increasing"):
        list(iter_track_table(truncated, 1000))


@pytest.mark.parametrize("kind", ["distinct", "ties", "zeros and ties", "small steps"])
def test_wilcoxon_from_sorted_halves_equals_scipy(kind, monkeypatch):
    from scipy import stats

    from armtrack.validation import streamed_stats

    monkeypatch.setattr(streamed_stats, "LOOKUP_BLOCK", 97)  # several lookups per half
    rng = np.random.default_rng(len(kind))
    difference = rng.normal(0.03, 1.0, size=3001)
    if kind == "ties":
        difference = np.round(difference, 1)
    elif kind == "zeros and ties":
        difference = np.round(difference)
        difference[:200] = 0.0
    elif kind == "small steps":
        difference = np.round(difference * 3) / 3
    npt.assert_allclose(streamed_stats.wilcoxon_p(difference.copy()),
                        stats.wilcoxon(difference).pvalue, rtol=1e-12, atol=1e-300)


def test_pair_sums_equal_the_whole_series_statistics():
    from scipy import stats

    from armtrack.validation import agreement, streamed_stats

    rng = np.random.default_rng(3)
    estimate = 1.0 + np.cumsum(rng.normal(size=5000)) * 0.01
    reference = estimate + 0.002 + 0.001 * rng.normal(size=5000)
    reference[::7] = np.nan
    sums = streamed_stats.PairSums()
    for first in range(0, 5000, 333):
        sums.add(estimate[first:first + 333], reference[first:first + 333])
    ok = np.isfinite(reference)
    difference = (estimate - reference)[ok]
    npt.assert_allclose(sums.mean_sd_rms(), (difference.mean(), difference.std(ddof=1),
                                             np.sqrt(np.mean(difference**2))), rtol=1e-10)
    npt.assert_allclose(sums.pearson(), stats.pearsonr(estimate[ok], reference[ok]).statistic,
                        rtol=1e-12)
    npt.assert_allclose(sums.effective_correlation(),
                        agreement.effective_correlation(estimate, reference), rtol=1e-9)
    constant = streamed_stats.PairSums()
    constant.add(np.ones(100), np.linspace(0, 1, 100))
    assert np.isnan(constant.pearson())  # as the whole series give it: a side constant


def test_bootstrap_in_blocks_draws_the_same_resamples(monkeypatch):
    from armtrack.validation import agreement

    rng = np.random.default_rng(1)
    sums = (rng.integers(50, 80, 3000).astype(float), rng.normal(size=3000), rng.random(3000))
    picks = np.random.default_rng(0).integers(0, 3000, (agreement.BOOTSTRAP, 3000))
    whole = np.column_stack(agreement.limits_from_sums(*(part[picks] for part in sums)))
    monkeypatch.setattr(agreement, "BOOTSTRAP_BLOCK", 7000)  # 2 resamples a block
    npt.assert_array_equal(agreement._bootstrap_limits(sums, 0), whole)


@pytest.mark.parametrize("swing_deg", [60.0, 110.0])
@pytest.mark.parametrize("gap", [False, True])
def test_the_return_check_in_blocks_is_the_whole_ones(tmp_path, swing_deg, gap):
    """The cycles' return to their start (:func:`armtrack.core.cycles.returns_to_start`)
    read 37 rows at a time, as the whole path gives it: halves of a swing refused, whole
    repetitions kept, with and without a gap across a cycle's start."""
    from armtrack.core import cycles as cycle_cutting
    from armtrack.validation.long_validation import SeriesStore, _returns_to_start

    t = np.arange(0.0, 14.0, 1.0 / 50.0)
    flexion = np.deg2rad(10.0 + swing_deg * (1.0 - np.cos(np.pi * np.maximum(t - 2.0, 0))) / 2)
    wrist = np.column_stack([0.25 * np.sin(flexion), np.zeros_like(t), -0.25 * np.cos(flexion)])
    valid = np.ones(len(t), dtype=bool)
    if gap:
        valid[195:210] = False  # across the trough at 4 s
    store = SeriesStore(str(tmp_path))
    for k, axis in enumerate("xyz"):
        store.append(f"reference:wrist_{axis}", wrist[:, k])
    masked = np.where(valid[:, None], wrist, np.nan)
    whole = [slice(a, a + 100) for a in range(200, 600, 100)]  # trough to trough
    halves = [slice(a, a + 50) for a in range(150, 650, 50)]
    streamed = _returns_to_start(store, valid, len(t), 37)
    for cycles in (whole, halves):
        assert streamed(cycles) == cycle_cutting.returns_to_start(masked, cycles)
    assert streamed(whole) and not streamed(halves)  # a half ends at the swing's far end
    store.close()
