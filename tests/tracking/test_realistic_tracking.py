"""The default against plain VQF on what real arms do: sessions that end mid-movement, a
relaxed start, continuous shrugs, and the whole realistic profile (the benchmark's
robustness matrix, one seed each)."""

import warnings

import numpy as np
import pytest

from armtrack.core.geometry import rigid_transform
from armtrack.simulate import ArmGeometry, Realism, SensorMount, simulate_task
from armtrack.tracking.pipeline import track
from armtrack.validation.metrics import aligned_position_errors, rms

FS = 25.0


def _geometry(seed: int) -> ArmGeometry:
    """A subject as the benchmark draws one (its random_geometry, same ranges)."""
    rng = np.random.default_rng(1000 + seed)
    return ArmGeometry(
        upper_arm_length=rng.uniform(0.27, 0.33), forearm_length=rng.uniform(0.24, 0.29),
        upper_arm_sensor=SensorMount(rng.uniform(0.02, 0.03), rng.uniform(0.04, 0.05),
                                     rng.uniform(-np.pi, np.pi)),
        forearm_sensor=SensorMount(rng.uniform(0.02, 0.03), rng.uniform(0.025, 0.035),
                                   rng.uniform(-np.pi, np.pi)),
        facing=rng.uniform(-np.pi, np.pi), shoulder_height=rng.uniform(1.0, 1.1))


def _scored(result, truth) -> dict:
    """Per-axis position RMS (cm) after one rigid alignment on all joints, angle RMS (deg)."""
    joints = ("wrist", "elbow", "shoulder")
    refs = {j: truth[[f"{j}_{a}" for a in "xyz"]].to_numpy() for j in joints}
    est = {j: getattr(result, j) for j in joints}
    transform = rigid_transform(np.vstack(list(est.values())), np.vstack(list(refs.values())))
    row = {j: 100 * aligned_position_errors(est[j], refs[j], transform)["rms"] for j in joints}
    row["flexion"] = rms(np.rad2deg(result.elbow_flexion) - truth.elbow_flexion)
    row["rotation"] = rms(np.rad2deg(result.forearm_rotation) - truth.forearm_rotation)
    return row


def _both(task, realism, seed):
    geometry = _geometry(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        session = simulate_task(task, geometry, fs=FS, seed=seed, optical=False,
                                realism=realism)
        lengths = session.info["measured_lengths_m"]
        results = {method: track(session.imu, lengths["upper_arm_length"],
                                 lengths["forearm_length"], method)
                   for method in ("armtrack", "vqf")}
    return session, results


@pytest.mark.parametrize("task, realism, seed", [
    ("rotation", Realism.only("end_mid_movement"), 1),
    ("reaching", Realism.only("relaxed_start"), 2),
    ("shrugging", Realism.only("continuous_shrugs"), 0),
    ("reaching", Realism.realistic(), 1),
    ("rotation", Realism.realistic(), 3),
    ("circle", Realism.realistic(), 0),
])
def test_default_is_no_worse_than_plain_vqf(task, realism, seed):
    session, results = _both(task, realism, seed)
    ours, theirs = (_scored(results[m], session.truth) for m in ("armtrack", "vqf"))
    for metric in ("wrist", "elbow", "flexion", "rotation"):
        # 2 % and a hundredth for the rounding of equal results
        assert ours[metric] <= 1.02 * theirs[metric] + 0.01, metric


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
    """Realistic rotation task (the matrix's strongest cell): the fitted elbow axes bring
    flexion and wrist well under plain VQF's."""
    session, results = _both("rotation", Realism.realistic(), 3)
    ours, theirs = (_scored(results[m], session.truth) for m in ("armtrack", "vqf"))
    assert results["armtrack"].info.alignment == "elbow axes"
    assert ours["flexion"] < 0.6 * theirs["flexion"]
    assert ours["wrist"] < 0.6 * theirs["wrist"]
