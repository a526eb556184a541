"""Range of motion: extremes of known curves, written out by hand."""

import numpy as np
import numpy.testing as npt
import pytest

from armtrack.tracking.range_of_motion import (
    ANGLE_NAMES,
    MIN_ELEVATION_FOR_PLANE,
    RangeSums,
    angle_range,
    arm_range_of_motion,
    arm_range_sums,
    ranges_record,
    summed_ranges,
)

TIME = np.linspace(0.0, 10.0, 501)


def _swing(low_deg: float, high_deg: float) -> np.ndarray:
    """rad: a cosine swing between two angles (deg), five cycles."""
    middle, half = (high_deg + low_deg) / 2, (high_deg - low_deg) / 2
    return np.deg2rad(middle - half * np.cos(2 * np.pi * 0.5 * TIME))


@pytest.mark.parametrize(("low", "high"), [(10.0, 120.0), (-60.0, 75.0), (0.0, 0.0)])
def test_the_extremes_are_the_curves(low, high):
    found = angle_range("elbow flexion", _swing(low, high))
    npt.assert_allclose(np.rad2deg([found.minimum, found.maximum]), [low, high], atol=1e-9)
    npt.assert_allclose(np.rad2deg(found.extent), high - low, atol=1e-9)
    assert found.samples == len(TIME)


@pytest.mark.parametrize("offset_deg", [-5.0, 3.0])
def test_a_constant_offset_moves_the_extremes_not_the_arc(offset_deg):
    """A strap tilted within the flexion plane adds a constant to flexion."""
    true, tilted = angle_range("f", _swing(10, 120)), angle_range(
        "f", _swing(10, 120) + np.deg2rad(offset_deg))
    npt.assert_allclose(np.rad2deg(tilted.minimum - true.minimum), offset_deg, atol=1e-9)
    npt.assert_allclose(tilted.extent, true.extent, atol=1e-12)


def test_a_range_across_180_deg_is_not_a_whole_turn():
    wrapped = np.angle(np.exp(1j * _swing(160.0, 200.0)))  # as angles come: within +-180
    assert wrapped.min() < -np.pi / 2 < np.pi / 2 < wrapped.max()
    found = angle_range("plane", wrapped)
    npt.assert_allclose(np.rad2deg(found.extent), 40.0, atol=1e-9)
    npt.assert_allclose(np.rad2deg(found.minimum), 160.0, atol=1e-9)
    npt.assert_allclose(np.rad2deg(found.maximum), 200.0, atol=1e-9)


def test_missing_and_masked_samples_are_left_out():
    values = _swing(10, 120)
    values[100:120] = np.nan
    use = np.ones(len(values), dtype=bool)
    use[values > np.deg2rad(100)] = False
    found = angle_range("f", values, use)
    assert found.samples == np.sum(use & np.isfinite(values))
    kept = values[use & np.isfinite(values)]
    npt.assert_allclose([found.minimum, found.maximum], [kept.min(), kept.max()], atol=1e-12)
    empty = angle_range("f", np.full(10, np.nan))
    assert empty.samples == 0 and np.isnan(empty.minimum) and np.isnan(empty.extent)


def test_the_shoulder_plane_and_rotation_only_where_the_arm_is_raised():
    elevation = _swing(0.0, 90.0)
    raised = elevation >= MIN_ELEVATION_FOR_PLANE
    plane = np.where(raised, np.deg2rad(80.0), np.deg2rad(-150.0))  # undefined when hanging
    rotation = np.where(raised, _swing(-30.0, 40.0), np.deg2rad(170.0))
    ranges = arm_range_of_motion(_swing(5, 130), _swing(-70, 80),
                                 np.column_stack([plane, elevation, rotation]))
    assert [r.angle for r in ranges] == list(ANGLE_NAMES)
    by_name = {r.angle: r for r in ranges}
    npt.assert_allclose(np.rad2deg(by_name["shoulder plane of elevation"].extent), 0.0,
                        atol=1e-9)
    npt.assert_allclose(np.rad2deg(by_name["shoulder elevation"].maximum), 90.0, atol=1e-9)
    assert by_name["shoulder plane of elevation"].samples == raised.sum()
    rotation_found = by_name["shoulder axial rotation"]
    assert np.rad2deg(rotation_found.maximum) < 40.0 + 1e-9
    assert np.rad2deg(rotation_found.minimum) > -30.0 - 1e-9
    npt.assert_allclose(np.rad2deg(by_name["elbow flexion"].extent), 125.0, atol=1e-9)
    hanging = arm_range_of_motion(_swing(5, 130), _swing(-70, 80),
                                  np.column_stack([plane, np.full_like(TIME, 0.1), rotation]))
    assert hanging[2].samples == 0 and np.isnan(hanging[4].extent)


def test_shoulder_angles_must_be_three_columns():
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        arm_range_of_motion(TIME, TIME, np.zeros((len(TIME), 2)))


def _tracked_and_true(task: str, realism, seed: int):
    """The default's ranges of a matrix session (its subject: geometry seed 1000 + seed)
    and the truth's, by angle."""
    import warnings

    from armtrack.simulate import random_geometry, simulate_task
    from armtrack.tracking.pipeline import track

    geometry = random_geometry(np.random.default_rng(1000 + seed))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task(task, geometry, fs=25.0, seed=seed, optical=False,
                                realism=realism)
        lengths = session.info["measured_lengths_m"]
        result = track(session.imu, lengths["upper_arm_length"], lengths["forearm_length"])
    truth = np.deg2rad(session.truth[["elbow_flexion", "forearm_rotation",
                                      "shoulder_plane_of_elevation", "shoulder_elevation",
                                      "shoulder_axial_rotation"]].to_numpy())
    found = arm_range_of_motion(result.elbow_flexion, result.forearm_rotation,
                                result.shoulder_angles)
    true = arm_range_of_motion(truth[:, 0], truth[:, 1], truth[:, 2:])
    return ({r.angle: r for r in found}, {r.angle: r for r in true})


def test_tracked_ranges_on_the_ideal_simulator():
    found, true = _tracked_and_true("reaching", None, 0)
    for angle in ("elbow flexion", "shoulder elevation"):  # 0.25 and 0.21 deg off, seed 0
        npt.assert_allclose(np.rad2deg(found[angle].extent), np.rad2deg(true[angle].extent),
                            atol=0.5, err_msg=angle)


def test_a_strap_tilt_moves_flexion_s_extremes_not_its_range():
    """Reaching with tilted straps, seed 7: flexion's ends 5.3 and 5.2 deg off, its range
    0.14 deg (seeds 0-9: ends off by up to 7.4 deg, the range by under 1 deg in 7 of 10).
    On the realistic profile the range moves too (by -2.2 to +6.3 deg over seeds 0-9): the
    carrying angle's oblique hinge reads the straight arm's end differently from the bent
    one's, so a strap's tilt no longer shifts both ends alike."""
    from armtrack.simulate import Realism

    found, true = _tracked_and_true("reaching", Realism.only("strap_tilt"), 7)
    flexion, truth = found["elbow flexion"], true["elbow flexion"]
    assert abs(np.rad2deg(flexion.minimum - truth.minimum)) > 4.0
    assert abs(np.rad2deg(flexion.maximum - truth.maximum)) > 4.0
    assert abs(np.rad2deg(flexion.extent - truth.extent)) < 0.5


def test_forearm_rotation_s_range_is_the_skin_s():
    """Realistic rotation test: the skin under the forearm's sensor follows about 90 % of
    pronation (the simulator's soft tissue), so the range comes out about a tenth short."""
    from armtrack.simulate import Realism

    found, true = _tracked_and_true("rotation", Realism.realistic(), 0)
    ratio = found["forearm rotation"].extent / true["forearm rotation"].extent
    npt.assert_allclose(ratio, 0.91, atol=0.03)  # 0.909 on seed 0


@pytest.mark.parametrize("cut", [1, 137, 400])
def test_a_range_below_zero_is_read_within_180_in_windows_too(cut):
    # both readings span the same but for rounding (these two ends: the 0-360 reading's
    # span came out narrower by an ulp, and the range was given as 288.6-291.8 deg); the
    # +-180 one is taken, in windows as in the whole
    low, high = -71.35347484267422, -68.19518113256325
    values = np.deg2rad(low + (high - low) * np.sin(np.linspace(0.0, 9.0, 500)) ** 2)
    values[[0, -1]] = np.deg2rad([low, high])
    whole = angle_range("shoulder axial rotation", values)
    summed = RangeSums().add(values[:cut]).add(values[cut:]).range("shoulder axial rotation")
    assert whole == summed
    npt.assert_allclose(np.rad2deg([whole.minimum, whole.maximum]), [low, high])


@pytest.mark.parametrize("cut", [1, 137, 400])
def test_windows_add_up_to_the_whole(cut):
    """A recording tracked in windows: the ranges of its windows' sums are the whole's,
    a plane of elevation across +-180 deg included."""
    elevation = _swing(0.0, 90.0)
    plane = np.angle(np.exp(1j * _swing(150.0, 210.0)))
    shoulder = np.column_stack([plane, elevation, _swing(-30.0, 40.0)])
    angles = (_swing(5, 130), _swing(-70, 80), shoulder)
    whole = arm_range_of_motion(*angles)
    first = arm_range_sums(*(a[:cut] for a in angles))
    both = arm_range_sums(*(a[cut:] for a in angles), sums=first)
    assert summed_ranges(both) == whole
    record = ranges_record(whole)
    assert list(record) == list(ANGLE_NAMES)
    assert record["elbow flexion"] == {"LeastDeg": 5.0, "GreatestDeg": 130.0,
                                       "RangeDeg": 125.0, "Samples": len(TIME)}
    raised = elevation >= MIN_ELEVATION_FOR_PLANE  # the plane only there, read in 0-360
    expected = np.rad2deg(np.ptp(np.mod(plane[raised], 2 * np.pi)))
    assert expected < 60.0 and np.rad2deg(np.ptp(plane[raised])) > 300.0
    npt.assert_allclose(record["shoulder plane of elevation"]["RangeDeg"], expected, atol=0.05)
    assert ranges_record(arm_range_of_motion(*angles[:2], np.zeros((len(TIME), 3))))[
        "shoulder axial rotation"] == {"LeastDeg": None, "GreatestDeg": None,
                                       "RangeDeg": None, "Samples": 0}
