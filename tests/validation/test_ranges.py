"""Range of motion per repetition, IMUs against optical (``armtrack.validation.ranges``):
hand values, the classical Bland-Altman limits they reduce to, and the validation's own
tables on a simulated session."""

from __future__ import annotations

import warnings

import numpy as np
import numpy.testing as npt
import pandas as pd
import pytest

from armtrack.io.markers import from_recording
from armtrack.reports import plots
from armtrack.simulate import simulate_task
from armtrack.simulate.realism import Realism
from armtrack.tracking.pipeline import track
from armtrack.validation import ranges
from armtrack.validation.agreement import study_agreement
from armtrack.validation.validate import validate
from tests.conftest import GEOMETRY


def _cycles(n_cycles: int, length: int) -> list[slice]:
    return [slice(k * length, (k + 1) * length) for k in range(n_cycles)]


def test_ranges_by_hand_over_the_paired_samples():
    imu = np.array([0.0, 10.0, 50.0, 20.0, 5.0, 60.0, 40.0, 30.0, 1.0, 2.0])
    optical = np.array([1.0, 12.0, 48.0, 21.0, 4.0, np.nan, 41.0, 29.0, np.nan, np.nan])
    found = ranges.cycle_ranges("elbow_flexion", imu, optical,
                                [slice(0, 5), slice(4, 14), slice(8, 10)], offset=100)
    # the first cycle is whole; the second (7 samples past the end: 6 kept, 5 paired of 6)
    # is below 90 % paired; the third has no optical sample
    npt.assert_array_equal(found.imu_least, [0.0, np.nan, np.nan])
    npt.assert_array_equal(found.imu_greatest, [50.0, np.nan, np.nan])
    npt.assert_array_equal(found.optical_range, [47.0, np.nan, np.nan])
    npt.assert_array_equal(found.difference, [3.0, np.nan, np.nan])
    npt.assert_array_equal(found.starts, [100, 104, 108])
    npt.assert_array_equal(found.stops, [105, 114, 110])


def test_a_gap_on_one_side_shortens_neither_range():
    """With 9 of 10 samples paired, the IMU's extreme at the optical gap is left out too."""
    imu = np.linspace(0.0, 90.0, 10)
    optical = imu.copy()
    optical[-1] = np.nan
    found = ranges.cycle_ranges("elbow_flexion", imu, optical, [slice(0, 10)])
    npt.assert_allclose(found.imu_range, [80.0])
    npt.assert_allclose(found.difference, [0.0], atol=1e-12)


@pytest.mark.parametrize("offset, scale", [(7.0, 1.0), (-3.0, 0.9)])
def test_offset_leaves_the_range_and_scale_shrinks_it(offset, scale):
    t = np.arange(400) / 25.0
    angle = 60.0 + 40.0 * np.sin(2 * np.pi * t / 4.0)  # 80 deg arcs, 4-s repetitions
    found = ranges.cycle_ranges("elbow_flexion", scale * angle + offset, angle,
                                _cycles(4, 100))
    npt.assert_allclose(found.difference, (scale - 1.0) * found.optical_range, atol=1e-9)
    npt.assert_allclose(found.optical_range, 80.0, atol=0.1)


def test_range_agreement_is_the_classical_bland_altman_over_the_cycles():
    rng = np.random.default_rng(3)
    t = np.arange(2000) / 25.0
    cycles = _cycles(20, 100)
    reference = 70.0 + 35.0 * np.sin(2 * np.pi * t / 4.0) * (1 + 0.1 * rng.standard_normal(
        2000).cumsum() / 50)
    estimate = reference + rng.normal(0.0, 1.5, 2000)
    found = ranges.cycle_ranges("elbow_flexion", estimate, reference, cycles)
    row = found.agreement("reaching")
    # independently: per-cycle ranges, then mean +- 1.96 SD (Bland & Altman 1986)
    by_hand = np.array([np.ptp(estimate[c]) - np.ptp(reference[c]) for c in cycles])
    sd = by_hand.std(ddof=1)
    assert row["n_cycles"] == 20 and row["quantity"] == ranges.RANGE_QUANTITY
    npt.assert_allclose(row["bias"], by_hand.mean(), rtol=1e-12)
    npt.assert_allclose([row["loa_low"], row["loa_high"]],
                        [by_hand.mean() - 1.96 * sd, by_hand.mean() + 1.96 * sd], rtol=1e-12)
    imu = np.array([np.ptp(estimate[c]) for c in cycles])
    optical = np.array([np.ptp(reference[c]) for c in cycles])
    ccc = 2 * np.cov(imu, optical, ddof=0)[0, 1] / (imu.var() + optical.var()
                                                     + (imu.mean() - optical.mean()) ** 2)
    npt.assert_allclose(row["ccc"], ccc, rtol=1e-12)


def test_an_angle_held_still_is_not_compared():
    """Forearm rotation while reaching: its range is the systems' noise, left out."""
    rng = np.random.default_rng(0)
    cycles = _cycles(5, 100)
    still = ranges.cycle_ranges("forearm_rotation", rng.normal(0, 0.2, 500),
                                rng.normal(0, 0.8, 500), cycles)
    t = np.arange(500) / 25.0
    moving = ranges.cycle_ranges("elbow_flexion", 50 + 30 * np.sin(2 * np.pi * t / 4),
                                 50 + 30 * np.sin(2 * np.pi * t / 4), cycles)
    assert not ranges.moved(still) and ranges.moved(moving)
    tables = ranges.range_tables("reaching", [moving, still])
    assert set(tables.ranges.angle) == {"elbow_flexion"} and len(tables.ranges) == 5
    assert [row["location"] for row in tables.agreement] == ["elbow_flexion"]
    assert len(tables.differences) == 5
    assert ranges.range_tables("reaching", [still]).ranges.empty


def _validated(task: str, seed: int, realism: Realism):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task(task, GEOMETRY, seed=seed, realism=realism)
        tracked = track(session.imu, GEOMETRY.upper_arm_length, GEOMETRY.forearm_length)
        return tracked, validate(tracked, from_recording(session.optical))


def test_validation_ranges_are_the_cycles_extremes_of_its_own_series():
    tracked, result = _validated("reaching", 0, Realism.ideal())
    table = result.ranges
    assert list(table.columns) == ranges.RANGE_COLUMNS
    flexion = table[table.angle == "elbow_flexion"]
    assert len(flexion) == result.sync["cycles"] >= 3
    assert "forearm_rotation" not in set(table.angle)  # reaching keeps it still
    for row in flexion.itertuples():
        rows = slice(row.start, row.stop)
        imu = result.tracked["elbow_flexion"][rows]
        optical = result.reference["elbow_flexion"][rows]
        paired = np.isfinite(imu) & np.isfinite(optical)  # the markers' occlusions left out
        assert paired.mean() >= ranges.MIN_PAIRED_FRACTION
        npt.assert_allclose(row.imu_range, np.ptp(imu[paired]))
        npt.assert_allclose(row.optical_range, np.ptp(optical[paired]))
    # an ideal arm: each repetition's 85-90 deg arc within a degree of the markers'
    npt.assert_allclose(flexion.difference, 0.0, atol=1.0)
    found = result.agreement.set_index(["location", "quantity"]).loc[("elbow_flexion",
                                                                      "range")]
    npt.assert_allclose(found.bias, flexion.difference.mean(), rtol=1e-12)
    assert len(result.cycle_differences.query("quantity == 'range'")) == len(flexion)


def test_the_skin_shortens_the_imus_rotation_range_against_the_markers():
    """Realistic: the skin under the forearm IMU follows about 90 % of pronation
    (``armtrack.simulate.realism``), the markers' wand the bone: each repetition's 130-135
    deg arc reads about 7-11 % short."""
    _, result = _validated("rotation", 0, Realism.realistic())
    rotation = result.ranges[result.ranges.angle == "forearm_rotation"].dropna()
    assert len(rotation) >= 3
    ratio = rotation.imu_range / rotation.optical_range
    npt.assert_allclose(ratio, 0.91, atol=0.03)


def test_study_level_range_agreement_from_two_subjects():
    parts = []
    for subject, seed in (("01", 0), ("02", 1)):
        _, result = _validated("reaching", seed, Realism.ideal())
        parts.append(result.cycle_differences.assign(subject=subject))
    study = study_agreement(pd.concat(parts, ignore_index=True))
    row = study.set_index(["location", "quantity"]).loc[("elbow_flexion", "range")]
    assert row.subjects == 2 and row.cycles == sum(
        len(p.query("quantity == 'range'")) for p in parts)
    assert row.loa_low < row.bias < row.loa_high and abs(row.bias) < 0.5


def test_range_figure_one_panel_per_compared_angle():
    _, result = _validated("reaching", 0, Realism.ideal())
    figure = plots.cycle_ranges(result.ranges, result.agreement, title="reaching")
    assert [ax.get_title() for ax in figure.axes] == [
        f"elbow flexion: {result.sync['cycles']} repetitions"]
    texts = [t.get_text() for t in figure.axes[0].texts]
    bias = result.agreement.query("quantity == 'range'").bias.iloc[0]
    assert f"bias {bias:.2f}" in texts
    assert plots.cycle_ranges(result.ranges.iloc[:0]) is None


def test_validate_says_each_repetitions_range_agreement(tmp_path, capsys):
    """``armtrack validate`` prints the range rows of its agreement.tsv, one line per angle."""
    from armtrack.cli import main
    from armtrack.io import bids
    from armtrack.io.track_table import write_track_sidecar
    from armtrack.io.tsv import write_array
    from armtrack.tracking.pipeline import TRACK_COLUMNS

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task("rotation", seed=2)
        result = track(session.imu, 0.3, 0.26)
    table = tmp_path / "rotation_track.tsv"
    write_array(table, result.to_array(), TRACK_COLUMNS)
    write_track_sidecar(table, result.info.sidecar())
    optical = tmp_path / "sub-01_task-rotation_tracksys-optical_motion.tsv"
    bids.write_motion(optical, session.optical)
    assert main(["validate", str(table), str(optical), "--no-figures", "--test", "rotation",
                 "--out", str(tmp_path / "v")]) == 0
    said = capsys.readouterr().out
    agreement = pd.read_csv(tmp_path / "v" / "agreement.tsv", sep="\t")
    row = agreement[(agreement.quantity == "range")
                    & (agreement.location == "forearm_rotation")].iloc[0]
    assert (f"range of motion per repetition, IMUs - markers: forearm rotation "
            f"{row.bias:+.2f} deg, limits {row.loa_low:+.2f} to {row.loa_high:+.2f} "
            f"({row.n_cycles} repetitions)") in said
