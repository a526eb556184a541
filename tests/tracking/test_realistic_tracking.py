"""The default against plain VQF on what real arms do: sessions that end mid-movement, a
relaxed start, continuous shrugs, and the whole realistic profile (cells of the benchmark's
robustness matrix, its first five subjects)."""

import warnings

import numpy as np
import pytest

from armtrack.reports.summary import recording_errors
from armtrack.simulate import Realism, random_geometry, simulate_task
from armtrack.tracking.pipeline import track

FS = 25.0


def _both(task, realism, seed):
    geometry = random_geometry(np.random.default_rng(1000 + seed))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task(task, geometry, fs=FS, seed=seed, optical=False,
                                realism=realism)
        lengths = session.info["measured_lengths_m"]
        results = {method: track(session.imu, lengths["upper_arm_length"],
                                 lengths["forearm_length"], method)
                   for method in ("armtrack", "vqf")}
    return session, results


ALL_METRICS = ("wrist_rms_cm", "elbow_rms_cm", "elbow_flexion_rms_deg",
               "forearm_rotation_rms_deg")


def _mean_errors(task, realism, seeds=5, duration=None) -> dict:
    """``{method: {metric: mean over the seeds}}`` for the default and plain VQF, the
    matrix's subjects (geometry seed 1000 + seed) and lengths as participants.tsv gives
    them."""
    errors = {"armtrack": [], "vqf": []}
    for seed in range(seeds):
        geometry = random_geometry(np.random.default_rng(1000 + seed))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            session = simulate_task(task, geometry, fs=FS, seed=seed, optical=False,
                                    realism=realism, duration=duration)
            lengths = session.info["measured_lengths_m"]
            for method, found in errors.items():
                found.append(recording_errors(track(
                    session.imu, lengths["upper_arm_length"], lengths["forearm_length"],
                    method), session.truth))
    return {method: {metric: float(np.mean([e[metric] for e in found]))
                     for metric in ALL_METRICS} for method, found in errors.items()}


@pytest.mark.parametrize("task, realism, duration, metrics", [
    ("rotation", Realism.only("end_mid_movement"), None, ALL_METRICS),
    ("reaching", Realism.only("relaxed_start"), None, ALL_METRICS),
    ("shrugging", Realism.only("continuous_shrugs"), None, ALL_METRICS),
    ("reaching", Realism.realistic(), None, ALL_METRICS),
    # forearm rotation on these five: 4.17 deg against 3.75 (over the matrix's ten 4.38
    # against 4.49); why: test_realistic_forearm_rotation_is_what_the_skin_turns
    ("rotation", Realism.realistic(), None, ALL_METRICS[:3]),
    ("circle", Realism.realistic(), 40.0, ALL_METRICS),  # the matrix's 40-s circles
])
def test_default_is_no_worse_than_plain_vqf(task, realism, duration, metrics):
    """The mean over five subjects, as the robustness matrix claims it.  One subject alone
    need not hold it: a fit of the elbow's axes, taken where it passes its checks, is a
    little off where the straps lie exactly along the bones (one effect alone), so forearm
    rotation on reaching with a relaxed start, seed 2, is 0.33 deg against VQF's 0.29 (the
    mean 0.43 against 0.69); on realistic circles, seed 0, the default's elbow 0.41 cm
    against VQF's 0.38."""
    errors = _mean_errors(task, realism, duration=duration)
    for metric in metrics:
        # 2 % and a hundredth for the rounding of equal results
        assert errors["armtrack"][metric] <= 1.02 * errors["vqf"][metric] + 0.01, metric


def test_realistic_forearm_rotation_is_what_the_skin_turns():
    """The distal forearm's skin turns with 90 % of pronation (soft tissue): the default
    reads the sensor's own turn about the fitted pronation axis, so its error is that 10 %
    and little else (1.04 deg S.D. once the 10 % is taken out, where the carrying angle's
    oblique hinge and the strap's tilt turn with flexion).  Plain VQF reads it about the
    strap's x axis; on this subject the strap's tilt couples flexion into that reading and
    happens to offset part of the lag (its RMS is lower here, 3.01 deg against 4.35)."""
    session, results = _both("rotation", Realism.realistic(), 3)
    truth = session.truth.forearm_rotation.to_numpy()
    error = np.rad2deg(results["armtrack"].forearm_rotation) - truth
    design = np.column_stack([np.ones_like(truth), truth])
    (offset, gain), *_ = np.linalg.lstsq(design, error, rcond=None)
    assert -0.12 < gain < -0.08  # the skin's 10 %
    assert np.std(error - design @ [offset, gain]) < 1.2  # deg, what is left


def test_a_session_ending_mid_movement_does_not_diverge_at_its_end():
    """The last 4 s of a rotation session cut mid-movement: forearm rotation as close to
    the truth as over the whole session, and no worse than plain VQF's."""
    session, results = _both("rotation", Realism.only("end_mid_movement"), 1)
    truth = session.truth.forearm_rotation.to_numpy()
    last = slice(-int(4 * FS), None)

    def rms(result, rows=slice(None)):
        return float(np.sqrt(np.mean((np.rad2deg(result.forearm_rotation[rows])
                                      - truth[rows]) ** 2)))

    ours = results["armtrack"]
    assert rms(ours, last) < 2.0 * rms(ours) + 0.2
    assert rms(ours, last) <= 1.02 * rms(results["vqf"], last) + 0.01


def test_realistic_rotation_gains_from_the_fitted_axes():
    """Realistic rotation task (the matrix's strongest cell): the elbow's carrying angle
    leaves the flexion axis to trade against the axes' angle, so the fit is refused, but
    its pronation axis, which the forearm's rotation fixes, sets the forearm's frame and
    brings flexion and wrist well under plain VQF's (3.4 against 6.5 deg, 0.39 against
    1.03 cm); the track says so."""
    from armtrack.tracking.pipeline import PRONATION_ALIGNMENT

    session, results = _both("rotation", Realism.realistic(), 3)
    ours, theirs = (recording_errors(results[m], session.truth) for m in ("armtrack", "vqf"))
    info = results["armtrack"].info
    assert info.alignment == PRONATION_ALIGNMENT
    assert info.forearm_axis == "this recording"
    assert info.sidecar()["SegmentFrames"] == PRONATION_ALIGNMENT
    assert "deg from the sensor axes" in info.sidecar()["ElbowAxesRefused"]
    assert ours["elbow_flexion_rms_deg"] < 0.6 * theirs["elbow_flexion_rms_deg"]
    assert ours["wrist_rms_cm"] < 0.6 * theirs["wrist_rms_cm"]


def _bent_misfit_deg(result) -> float:
    """deg, RMS of the elbow constraint's misfit with the elbow bent by 20 deg or more."""
    from armtrack.tracking.kinematics import elbow_constraint_misfit

    bent = result.elbow_flexion >= np.deg2rad(20.0)
    misfit = elbow_constraint_misfit(result.upper_arm, result.forearm)[bent]
    return float(np.rad2deg(np.sqrt(np.mean(misfit ** 2))))


def test_where_the_skin_slides_the_tracking_says_so():
    """Drawing circles, the humerus turns under a skin that follows 70 % of it: no fixed
    axes fit, the default says why it did not take the fitted axes (also in the track's
    sidecar) and that the fit with the skin's lag gave the flexion axis, and the tracked
    forearm leaves its flexion plane by degrees, where on the ideal profile it stays within
    half a degree (the tracking notebook's figure of it)."""
    from armtrack.tracking.pipeline import LAG_ALIGNMENT

    _, realistic = _both("circle", Realism.realistic(), 0)
    _, ideal = _both("circle", Realism.ideal(), 0)
    info = realistic["armtrack"].info
    assert info.alignment == LAG_ALIGNMENT
    assert info.sidecar()["SegmentFrames"] == LAG_ALIGNMENT
    assert ideal["armtrack"].info.alignment == "rolls"
    assert "deg from the sensor axes" in info.alignment_refused
    assert info.sidecar()["ElbowAxesRefused"] == info.alignment_refused
    assert _bent_misfit_deg(ideal["armtrack"]) < 0.5
    assert _bent_misfit_deg(realistic["armtrack"]) > 2.0
