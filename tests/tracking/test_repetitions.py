"""Range of motion per repetition from the IMUs alone: known curves, then a simulated arm
against its truth."""

import warnings

import numpy as np
import numpy.testing as npt
import pytest

from armtrack.simulate import Realism, random_geometry, simulate_task
from armtrack.tracking.pipeline import track
from armtrack.tracking.range_of_motion import ANGLE_NAMES, arm_range_of_motion
from armtrack.tracking.repetitions import (
    NO_REPETITIONS,
    REPETITION_COLUMNS,
    arm_repetitions,
)

FS = 50.0
TIME = np.arange(0.0, 14.0, 1.0 / FS)
#: the still start, then repetitions of 2 s
MOVING = TIME >= 2.0


def _arm(flexion_high_deg: np.ndarray | float, still: bool = False):
    """A reach in the sagittal plane with the elbow swinging 10 deg to
    ``flexion_high_deg``: the wrist follows the flexion (2.5 cm per 10 deg), the arm never
    raised (ISB elevation 10 deg)."""
    phase = np.where(MOVING, 1.0 - np.cos(2 * np.pi * 0.5 * (TIME - 2.0)), 0.0) / 2.0
    if still:
        phase = np.zeros_like(TIME)
    flexion = np.deg2rad(10.0 + (np.asarray(flexion_high_deg) - 10.0) * phase)
    wrist = np.column_stack([0.25 * np.sin(flexion), np.zeros_like(TIME),
                             -0.25 * np.cos(flexion)])
    shoulder = np.column_stack([np.zeros_like(TIME), np.full_like(TIME, np.deg2rad(10.0)),
                                np.zeros_like(TIME)])
    return TIME, wrist, flexion, np.zeros_like(TIME), shoulder


def test_each_repetition_has_the_arc_it_swung():
    highs = 10.0 + np.linspace(100.0, 80.0, len(TIME))  # tiring: each reach a little shorter
    cut = arm_repetitions(*_arm(highs), FS)
    # troughs at 4, 6, ..., 12 s (the still start is no trough, 14 s lies past the end)
    assert len(cut.items) == 4
    table = cut.table()
    assert list(table.columns) == REPETITION_COLUMNS
    flexion = table[table.angle == "elbow flexion"]
    # each repetition's peak lies mid-cycle: the swing's height there
    middles = [int(round((r.start + r.stop) / 2)) for r in cut.items]
    npt.assert_allclose(flexion["range"], highs[middles] - 10.0, atol=0.1)
    npt.assert_allclose(flexion.least, 10.0, atol=1e-6)
    assert np.all(np.diff(flexion["range"]) < 0)
    npt.assert_allclose(flexion.stop - flexion.start, 2.0, atol=2.5 / FS)


def test_angles_the_arm_never_reaches_are_left_out():
    cut = arm_repetitions(*_arm(90.0), FS)
    # elevation 10 deg: no plane of elevation, no axial rotation
    assert cut.angles() == ["elbow flexion", "forearm rotation", "shoulder elevation"]
    assert set(cut.table().angle) == set(cut.angles())


def test_a_still_recording_has_no_repetitions_and_says_why():
    cut = arm_repetitions(*_arm(90.0, still=True), FS)
    assert cut.items == [] and cut.signal is None
    assert cut.why == NO_REPETITIONS
    assert cut.table().empty and list(cut.table().columns) == REPETITION_COLUMNS
    assert cut.record() == {"Count": 0, "CutOn": None, "Why": NO_REPETITIONS,
                            "RangeOfMotion": {}}


def test_a_recording_without_a_wrist_path_has_no_repetitions():
    """Every row lost (NaN): nothing to cut, no direction to take, and no error."""
    time, wrist, flexion, rotation, shoulder = _arm(90.0)
    lost = np.full_like(wrist, np.nan)
    cut = arm_repetitions(time, lost, flexion * np.nan, rotation * np.nan, shoulder * np.nan,
                          FS)
    assert cut.items == [] and cut.why == NO_REPETITIONS


def test_the_record_summarises_the_ranges():
    highs = 10.0 + np.linspace(100.0, 80.0, len(TIME))
    cut = arm_repetitions(*_arm(highs), FS)
    ranges = cut.table().query("angle == 'elbow flexion'")["range"].to_numpy()
    summary = cut.record()["RangeOfMotion"]["elbow flexion"]
    npt.assert_allclose(summary["MeanRangeDeg"], ranges.mean(), atol=0.05)
    npt.assert_allclose(summary["SDRangeDeg"], ranges.std(ddof=1), atol=0.05)
    npt.assert_allclose([summary["LeastRangeDeg"], summary["GreatestRangeDeg"]],
                        [ranges.min(), ranges.max()], atol=0.05)
    assert cut.record()["Count"] == 4


def _truth_repetitions(truth, fs: float):
    """A simulation's true angles (N, 5) rad, in the order of ``ANGLE_NAMES``, and the
    repetitions the same rule cuts on its true wrist path and angles."""
    true_angles = np.deg2rad(truth[["elbow_flexion", "forearm_rotation",
                                    "shoulder_plane_of_elevation", "shoulder_elevation",
                                    "shoulder_axial_rotation"]].to_numpy())
    return true_angles, arm_repetitions(truth.time.to_numpy(),
                                        truth[["wrist_x", "wrist_y", "wrist_z"]].to_numpy(),
                                        true_angles[:, 0], true_angles[:, 1],
                                        true_angles[:, 2:], fs)


@pytest.mark.parametrize(("task", "angle", "tolerance"),
                         [("reaching", "elbow flexion", 1.0),
                          ("rotation", "elbow flexion", 1.0)])
def test_a_tracked_arm_cuts_the_truths_repetitions(task, angle, tolerance):
    """Realistic profile, one seed: the repetitions cut on the tracked arm are those cut on
    the truth, and each one's flexion range is the truth's over the same samples (measured
    -0.08 +- 0.06 deg reaching, +0.37 +- 0.08 rotation, seed 0)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task(task, random_geometry(np.random.default_rng(1000)), fs=25.0,
                                seed=0, optical=False, realism=Realism.profile("realistic"))
        lengths = session.info["measured_lengths_m"]
        result = track(session.imu, lengths["upper_arm_length"], lengths["forearm_length"])
    true_angles, true_cut = _truth_repetitions(session.truth, 25.0)
    cut = result.repetitions()
    assert len(cut.items) >= 3
    assert len(cut.items) == len(true_cut.items)
    npt.assert_allclose([r.start for r in cut.items], [r.start for r in true_cut.items],
                        atol=3)  # samples
    k = ANGLE_NAMES.index(angle)
    errors = [np.rad2deg(r.ranges[k].extent - arm_range_of_motion(
        true_angles[r.start:r.stop, 0], true_angles[r.start:r.stop, 1],
        true_angles[r.start:r.stop, 2:])[k].extent) for r in cut.items]
    npt.assert_allclose(errors, 0.0, atol=tolerance)


def test_a_curl_past_90_deg_is_not_cut_in_halves():
    """The wrist's arc about the elbow bulges past its ends when flexion passes 90 deg:
    its second direction has a trough at both ends of each swing, twice the repetitions,
    each half ending where the other began (the rule before :func:`returns_to_start`)."""
    from armtrack.core.cycles import active_span, principal_signal, segment_cycles

    _, wrist, *_ = _arm(110.0)
    span = active_span(wrist, int(2 * FS))
    second = np.full(len(wrist), np.nan)
    second[span] = principal_signal(wrist[span], 1)
    assert len(segment_cycles(second, FS)) == 10  # halves, from the first swing's top
    assert len(arm_repetitions(*_arm(110.0), FS).items) == 4


def test_a_real_arms_pushes_are_cut_as_the_markers_show_them():
    """Wheelchair racing (../shared/data/human-motion, right arm, 8 pushes), IMUs
    synthesised from its markers: the tracked arm's repetitions are the markers' truth's,
    each cut within 2 samples but one (measured at 25 Hz: 13 samples at the fifth push's
    start, 0-1 elsewhere), and each flexion range within 2 deg of the truth's."""
    from armtrack.io.markers import read_markers
    from armtrack.simulate.from_markers import simulate_from_markers
    from tests.conftest import shared

    markers = read_markers(shared("human-motion", "kinematics_racing_full.c3d"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_from_markers(markers, up="y", fs=25.0, seed=0)
        lengths = session.info["measured_lengths_m"]
        result = track(session.imu, lengths["upper_arm_length"], lengths["forearm_length"])
    true_angles, true_cut = _truth_repetitions(session.truth, 25.0)
    cut = result.repetitions()
    assert len(cut.items) == len(true_cut.items) == 8
    shifts = np.abs([a.start - b.start for a, b in zip(cut.items, true_cut.items, strict=True)])
    assert np.sum(shifts > 2) <= 1
    flexion = [r.ranges[0].extent for r in cut.items]
    true_flexion = [arm_range_of_motion(true_angles[r.start:r.stop, 0],
                                        true_angles[r.start:r.stop, 1],
                                        true_angles[r.start:r.stop, 2:])[0].extent
                    for r in cut.items]
    npt.assert_allclose(np.rad2deg(flexion), np.rad2deg(true_flexion), atol=2.0)


@pytest.mark.parametrize(("duration", "choice", "cut"),
                         [(600.0, "auto", True), (1800.0, "auto", True),
                          (1800.5, "auto", False), (7200.0, "on", True),
                          (60.0, "off", False)])
def test_which_recordings_are_cut(duration, choice, cut):
    from armtrack.tracking.repetitions import cut_by_default

    assert cut_by_default(duration, choice) is cut


def test_a_recording_not_cut_says_why():
    from armtrack.tracking.repetitions import LONG_RECORDING, Repetitions, not_cut_reason

    long = Repetitions.not_cut(not_cut_reason("auto"))
    assert long.why == LONG_RECORDING and long.record()["Count"] == 0
    assert "--repetitions off" in Repetitions.not_cut(not_cut_reason("off")).why
    with pytest.raises(ValueError, match="none of auto, on, off"):
        from armtrack.tracking.repetitions import cut_by_default
        cut_by_default(10.0, "sometimes")
