"""Dataset-level summary: track every IMU recording and compare with the simulation truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from armtrack.core.errors import ArmtrackError, quietly
from armtrack.io import bids
from armtrack.tracking import pipeline as tracking
from armtrack.tracking import zhou2008
from armtrack.validation.metrics import aligned_position_errors, rms


def truth_file(root: Path, motion_tsv: Path) -> Path | None:
    """Ground-truth table of a simulated recording, if the dataset has one."""
    ent = bids.parse_entities(motion_tsv)
    path = (root / "derivatives" / "simulation" / f"sub-{ent.get('sub')}" / "motion"
            / f"sub-{ent.get('sub')}_task-{ent.get('task')}_truth.tsv")
    return path if path.exists() else None


def recording_errors(result: tracking.TrackResult, truth: pd.DataFrame) -> dict[str, float]:
    """Paper-style errors of one tracked recording against its truth table.

    Positions: per-axis RMS averaged over x, y, z after one rigid alignment (fitted on the
    wrist, elbow and shoulder together), in cm; angles: RMS in deg.
    """
    from armtrack.core.geometry import rigid_transform

    joints = ("wrist", "elbow", "shoulder")
    refs = {j: truth[[f"{j}_{a}" for a in "xyz"]].to_numpy() for j in joints}
    transform = rigid_transform(np.vstack([getattr(result, j) for j in joints]),
                                np.vstack([refs[j] for j in joints]))
    out = {}
    for joint in joints:
        stats = aligned_position_errors(getattr(result, joint), refs[joint], transform)
        out[f"{joint}_rms_cm"] = 100 * stats["rms"]
    out["elbow_flexion_rms_deg"] = rms(np.rad2deg(result.elbow_flexion) - truth.elbow_flexion)
    out["forearm_rotation_rms_deg"] = rms(np.rad2deg(result.forearm_rotation)
                                          - truth.forearm_rotation)
    return out


def subject_lambda(root: Path, subject: str, lengths, cache: dict):
    """The paper's λ for a subject, fitted on its ``lambdacal`` recording (None without one)."""
    if subject not in cache:
        files = bids.find_recordings(root, subject=subject, task="lambdacal",
                                     tracking_system="imu")
        cache[subject] = None
        if files:
            cache[subject] = quietly(tracking.calibrate_lambda, bids.read_motion(files[0]),
                                     *lengths)
    return cache[subject]


def track_for_tables(recording: bids.Recording, lengths: tuple[float, float], method: str,
                     lambda_calibration=None, task: str | None = None, *,
                     axes_calibration=None) -> tracking.TrackResult:
    """Track as the batch tables do: warnings silenced, and ``zhou2008`` as the paper ran it:
    the λ estimator in the tests where the shoulder moves (shrugging; any task when ``task``
    is not known), the shoulder-originated frame elsewhere, and a fixed shoulder where the
    subject has no λ calibration.  ``axes_calibration``: the subject's
    :class:`~armtrack.tracking.axes_calibration.AxesCalibration`, for ``armtrack``."""
    options = {} if axes_calibration is None else {"axes_calibration": axes_calibration}
    if method == "zhou2008":
        uses_lambda = (lambda_calibration is not None
                       and (task is None or task in zhou2008.SHOULDER_ESTIMATOR_TASKS))
        options = ({"lambda_calibration": lambda_calibration} if uses_lambda
                   else {"shoulder_mode": "fixed"})
    return quietly(tracking.track, recording, *lengths, method, **options)


def summarise_dataset(root: Path, methods=tracking.METHODS) -> pd.DataFrame:
    """Track all IMU recordings of a dataset with each method; one row per task and method.

    Rows carry the mean over subjects of :func:`recording_errors` (truth needed; recordings
    without truth are tracked and counted, their errors left empty).  ``zhou2008`` uses the
    λ fitted on the subject's ``lambdacal`` recording (a fixed shoulder without one).
    """
    root = Path(root)
    files = bids.find_recordings(root, tracking_system="imu")
    if not files:
        raise ArmtrackError(root, "no IMU recordings (*_tracksys-imu_motion.tsv) found")
    participants = bids.read_participants(root)
    lambdas = {}
    rows = []
    for path in files:
        ent = bids.parse_entities(path)
        subject = ent.get("sub")
        if subject not in participants.index:
            raise ArmtrackError(root / "participants.tsv", f"no row for sub-{subject}")
        recording = bids.read_motion(path)
        truth_path = truth_file(root, path)
        truth = pd.read_csv(truth_path, sep="\t") if truth_path else None
        lengths = (participants.loc[subject, "upper_arm_length"],
                   participants.loc[subject, "forearm_length"])
        for method in methods:
            lam = subject_lambda(root, subject, lengths, lambdas) if method == "zhou2008" \
                else None
            result = track_for_tables(recording, lengths, method, lam, ent.get("task"))
            row = {"task": ent.get("task"), "method": method, "subject": subject}
            if truth is not None:
                row.update(recording_errors(result, truth))
            rows.append(row)
    table = pd.DataFrame(rows)
    numeric = [c for c in table.columns if c not in ("task", "method", "subject")]
    summary = table.groupby(["task", "method"], sort=True)[numeric].mean().reset_index()
    summary.insert(2, "subjects", table.groupby(["task", "method"], sort=True).size().to_numpy())
    return summary
