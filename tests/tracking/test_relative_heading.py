"""The forearm's heading relative to the upper arm without a magnetometer (6D).

The arms here are exact two-hinge elbows built with scipy's rotations (not the package's
simulator), whose forearm orientation is given a known heading error; then the simulator's
6D recordings through the whole pipeline, and IMUs synthesised from the real racing markers.
"""

import warnings
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.spatial.transform import Rotation

from armtrack.core.errors import ArmtrackWarning
from armtrack.io import bids
from armtrack.reports.summary import recording_errors
from armtrack.simulate import random_geometry
from armtrack.simulate.realism import Realism
from armtrack.simulate.session import simulate_task
from armtrack.tracking import pipeline, relative_heading
from tests.conftest import shared

FS = 25.0
START = int(2 * FS)


def _wxyz(rotation: Rotation) -> np.ndarray:
    return np.roll(rotation.as_quat(), 1, axis=-1)


def _two_hinge_arm(duration=60.0, flexion_peak=110.0, elevation_peak=60.0, seed=0,
                   pause=None):
    """``world_from_sensor`` (N, 4) of both sensors of an exact two-hinge elbow: the upper
    arm swings forward and out from hanging, the elbow flexes about the upper arm's z axis
    and the forearm pronates about its own x axis; each sensor rolled on its bone.
    ``pause``: (from, to) s with the arm hanging still."""
    t = np.arange(int(duration * FS)) / FS
    moving = np.clip((t - 2.0) / 2.0, 0.0, 1.0)  # still for 2 s, then in within 2 s
    if pause is not None:  # out of the motion and back within 2 s each way
        moving *= np.clip(np.maximum(pause[0] - t, t - pause[1]) / 2.0, 0.0, 1.0)
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, 4)
    elevation = np.deg2rad(elevation_peak) * moving * 0.5 * (1 - np.cos(0.7 * t + phase[0]))
    plane = np.deg2rad(40.0) * moving * np.sin(0.3 * t + phase[1])
    flexion = np.deg2rad(flexion_peak) * moving * 0.5 * (1 - np.cos(1.1 * t + phase[2]))
    pronation = np.deg2rad(50.0) * moving * np.sin(0.9 * t + phase[3])
    # the segment hanging: x (distal) down, y (anterior) forward, z (lateral) = x cross y
    hanging = Rotation.from_matrix(np.column_stack([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0],
                                                    [0.0, -1.0, 0.0]]))
    # elevation forward (about the world's lateral axis), then the plane about the vertical
    upper = (_about("z", plane) * _about("y", -elevation) * hanging)
    fore = upper * _about("z", flexion) * _about("x", pronation)
    rolls = rng.uniform(-np.pi, np.pi, 2)
    return (_wxyz(upper * _about("x", rolls[0])), _wxyz(fore * _about("x", rolls[1])), t)


def _about(axis: str, angle) -> Rotation:
    """Turns about one axis by each of ``angle`` (rad)."""
    return Rotation.from_euler(axis, np.asarray(angle)[..., None])


def _with_heading_error(fore: np.ndarray, error: np.ndarray) -> np.ndarray:
    """The forearm's orientation in a world turned by ``error`` (rad, (N,) or scalar)."""
    turn = _about("z", np.broadcast_to(error, fore.shape[:1]))
    return _wxyz(turn * Rotation.from_quat(np.roll(fore, -1, axis=1)))


def _wrapped_deg(angle):
    return np.rad2deg((np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi)


@pytest.mark.parametrize("error_deg", [-170.0, -60.0, 0.0, 35.0, 120.0])
def test_a_constant_heading_error_is_found(error_deg):
    upper, fore, _ = _two_hinge_arm()
    found = relative_heading.forearm_heading(
        upper, _with_heading_error(fore, np.deg2rad(error_deg)), FS, START)
    assert found.anchored and not found.ambiguous
    # the turn that brings the forearm back is minus the error
    assert_allclose(_wrapped_deg(found.angle() + np.deg2rad(error_deg)), 0.0, atol=0.3)


def test_a_drifting_heading_error_is_followed():
    """0.3 deg/s of drift over 2 minutes (36 deg): the windows follow it."""
    upper, fore, t = _two_hinge_arm(duration=120.0, seed=1)
    error = np.deg2rad(25.0 + 0.3 * t)
    found = relative_heading.forearm_heading(upper, _with_heading_error(fore, error), FS,
                                             START)
    inside = slice(int(12 * FS), int(108 * FS))  # between the first and last centres
    assert_allclose(_wrapped_deg(found.angle()[inside] + error[inside]), 0.0, atol=1.0)
    assert np.ptp(found.headings) > np.deg2rad(25.0)


def test_a_long_pause_and_the_ends_hold_the_heading():
    """40 s with the arm hanging still in the middle of 2 minutes of drift: no window inside
    the pause shows the heading, the estimate bridges it and takes up the drift after it;
    before the first and after the last window centre the heading is held."""
    upper, fore, t = _two_hinge_arm(duration=120.0, seed=4, pause=(40.0, 80.0))
    error = np.deg2rad(-50.0 + 0.2 * t)
    found = relative_heading.forearm_heading(upper, _with_heading_error(fore, error), FS,
                                             START)
    centres = found.centres / FS
    assert not np.any((centres > 52.0) & (centres < 68.0))  # windows wholly in the pause
    moving = (t > 12.0) & ((t < 38.0) | (t > 82.0)) & (t < 108.0)
    assert_allclose(_wrapped_deg(found.angle()[moving] + error[moving]), 0.0, atol=1.0)
    angle = found.angle()
    assert_array_equal(angle[:START], found.headings[0])
    assert_array_equal(angle[-5:], found.headings[-1])


def test_the_mirror_heading_is_refused_by_the_elbows_range(monkeypatch):
    """Turned by 180 deg (the roll found again, so turned too) the forearm keeps the
    constraint exactly; only the elbow's range tells them apart: that heading folds the
    elevated arm's elbow past 150 deg."""
    upper, fore, _ = _two_hinge_arm(seed=2)
    axis = Rotation.from_quat(np.roll(fore, -1, axis=1)).apply([1.0, 0.0, 0.0])
    grid = relative_heading.HEADING_GRID
    best, clarity = relative_heading._clarity(
        relative_heading.constraint_costs(upper, axis, grid))
    assert grid[best] == 0.0 and clarity > 100.0
    monkeypatch.setattr(relative_heading, "FLEXION_LIMIT", np.pi)  # no range
    costs = relative_heading.constraint_costs(upper, axis, grid)
    assert costs[np.argmin(np.abs(np.abs(grid) - np.pi))] < 1e-9
    assert relative_heading._clarity(costs)[1] < relative_heading.CLARITY


def _noisy(quats: np.ndarray, rng, sd_deg: float = 1.0) -> np.ndarray:
    """``quats`` (N, 4) each turned by a random rotation of ``sd_deg`` per axis (an
    orientation filter's error)."""
    noise = Rotation.from_rotvec(rng.normal(0.0, np.deg2rad(sd_deg), (len(quats), 3)))
    return _wxyz(Rotation.from_quat(np.roll(quats, -1, axis=1)) * noise)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_heading_and_its_mirror_tied_are_estimated_and_marked(monkeypatch, seed):
    """With the elbow's range out of the cost, a heading and its mirror keep the constraint
    equally: on noisy orientations the clearest window anchors the path all the same, on
    one of the two (within 1 deg), and the estimate is marked ambiguous."""
    monkeypatch.setattr(relative_heading, "FLEXION_LIMIT", np.pi)
    upper, fore, _ = _two_hinge_arm(seed=seed)
    rng = np.random.default_rng(seed)
    error = np.deg2rad(40.0)
    found = relative_heading.forearm_heading(
        _noisy(upper, rng), _noisy(_with_heading_error(fore, error), rng), FS, START)
    assert found.anchored and found.ambiguous
    assert 1.0 <= found.clarity < relative_heading.CLARITY
    left = _wrapped_deg(found.angle()[START:] + error)
    assert np.all((np.abs(left) < 1.0) | (np.abs(left) > 179.0))
    assert found.summary()["ambiguous"] is True
    message = relative_heading.ambiguity_message([found], "rec.tsv")
    assert message.startswith("rec.tsv: ") and "ambiguous" in message


def test_a_hanging_upper_arm_shows_no_heading_at_all():
    """The upper arm hangs still while the elbow flexes and the forearm turns (exact
    orientations): a turn about the vertical is a turn about the upper arm's own axis, so
    every heading keeps the constraint; nothing is estimated."""
    upper, fore, _ = _two_hinge_arm(elevation_peak=0.0)
    found = relative_heading.forearm_heading(upper, _with_heading_error(fore, 0.7), FS,
                                             START)
    assert not found.anchored and not found.ambiguous
    assert relative_heading.ambiguity_message([found], "rec.tsv") is None


def test_a_forearm_near_the_vertical_shows_nothing():
    """The arm hangs and the elbow bends 15 deg at most: no window shows the heading, so
    nothing is estimated."""
    upper, fore, _ = _two_hinge_arm(flexion_peak=15.0, elevation_peak=5.0)
    found = relative_heading.forearm_heading(upper, _with_heading_error(fore, 1.0), FS,
                                             START)
    assert not found.anchored
    assert_array_equal(found.angle(), 0.0)
    assert found.summary() == {"estimated": False}


def test_reading_by_rows_equals_the_arrays():
    upper, fore, _ = _two_hinge_arm(duration=50.0, seed=3)
    fore = _with_heading_error(fore, 0.7)
    reads = []

    def read(rows):
        reads.append(rows.stop - rows.start)
        return upper[rows], fore[rows]

    by_rows = relative_heading.estimate_relative_heading(read, len(upper), FS, START)
    whole = relative_heading.forearm_heading(upper, fore, FS, START)
    assert_array_equal(by_rows.headings, whole.headings)
    assert max(reads) <= relative_heading.WINDOW_DURATION * FS  # a window at a time


def _six_d(session):
    imu = session.imu
    return bids.Recording(imu.sampling_frequency,
                          {k: replace(p, mag=None) for k, p in imu.points.items()}, imu.task,
                          metadata=imu.metadata)


def _flexion_rms(recording, session, **options):
    lengths = session.info["measured_lengths_m"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = pipeline.track(recording, lengths["upper_arm_length"],
                                lengths["forearm_length"], **options)
    return recording_errors(result, session.truth)["elbow_flexion_rms_deg"], result


def test_6d_reaching_tracks_as_9d():
    """Seed 0 (the robustness matrix's subject 1000): its sensors' 6D headings start 80 deg
    apart; before, 6D flexion was 34 deg off (the hinge correction alone), with the
    magnetometers 0.3 (reports/benchmarks.md, "Without a magnetometer")."""
    geometry = random_geometry(np.random.default_rng(1000))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task("reaching", geometry, fs=FS, seed=0, optical=False,
                                realism=Realism.ideal())
    recording = _six_d(session)
    flexion, result = _flexion_rms(recording, session)
    assert flexion < 0.5
    found = result.info.relative_headings[0]
    assert found.anchored and abs(_wrapped_deg(found.headings[0]) + 81.0) < 3.0
    assert result.info.sidecar()["RelativeHeading"]["estimated"] is True
    assert_allclose(result.info.heading_correction[START:], found.angle()[START:])
    without, _ = _flexion_rms(recording, session, relative_heading=False)
    assert without > 10.0
    # with its magnetometers nothing is looked for, and the sidecar says nothing of it
    _, nine_d = _flexion_rms(session.imu, session)
    assert nine_d.info.relative_headings == []
    assert "RelativeHeading" not in nine_d.info.sidecar()


def _realistic_6d(task: str, seed: int, side: str, duration: float | None = None,
                  realism: Realism | None = None):
    """The robustness matrix's session of ``seed`` (subject 1000 + seed, realistic profile
    unless ``realism`` says otherwise, 25 Hz), without its magnetometers, and the session."""
    geometry = random_geometry(np.random.default_rng(1000 + seed))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task(task, geometry, fs=FS, seed=seed, optical=False,
                                duration=duration, realism=realism or Realism.realistic(),
                                side=side)
    return _six_d(session), session


def test_6d_rectangle_anchored_on_its_unclear_window():
    """Seed 9's rectangle (a left arm) on the realistic profile without the carrying angle:
    its clearest window's heading is ambiguous (clarity 1.08); anchored on it anyway,
    flexion is 4.3 deg RMS, where keeping the hinge correction instead gave 49 deg
    (reports/benchmarks.md, "Without a magnetometer").  With the carrying angle none of
    seeds 0-9's rectangles is ambiguous (clarity 1.5-5.4), so the case is made without it."""
    recording, session = _realistic_6d("rectangle", 9, "left", duration=40.0,
                                       realism=replace(Realism.realistic(),
                                                       carrying_angle=False))
    with pytest.warns(ArmtrackWarning, match="heading is ambiguous") as caught:
        lengths = session.info["measured_lengths_m"]
        result = pipeline.track(recording, lengths["upper_arm_length"],
                                lengths["forearm_length"])
    # the warning names the tracker's caller (here), as the tracker's other warnings do
    ambiguous = [w for w in caught if "heading is ambiguous" in str(w.message)]
    assert [w.filename for w in ambiguous] == [__file__]
    found = result.info.relative_headings[0]
    assert found.anchored and found.ambiguous
    assert result.info.sidecar()["RelativeHeading"]["ambiguous"] is True
    assert recording_errors(result, session.truth)["elbow_flexion_rms_deg"] < 6.0


def test_6d_imus_from_real_racing_markers():
    """IMUs synthesised from a real elbow's markers (wheelchair racing), without their
    magnetometers: flexion within 3 deg and forearm rotation within 6 deg of the markers
    (before: 29 and 71 deg; with the magnetometers 0.9 and 1.7)."""
    from armtrack.io.markers import read_markers
    from armtrack.simulate.from_markers import simulate_from_markers

    table = read_markers(shared("human-motion", "kinematics_racing_full.c3d"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_from_markers(table, up="y", fs=FS, seed=0)
    flexion, result = _flexion_rms(_six_d(session), session)
    errors = recording_errors(result, session.truth)
    assert flexion < 3.0
    assert errors["forearm_rotation_rms_deg"] < 6.0
    assert result.info.relative_headings[0].anchored
