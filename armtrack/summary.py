"""Dataset-level summary: track every IMU recording and compare with the simulation truth."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from . import bids, tracking
from .errors import ArmtrackError, ArmtrackWarning
from .metrics import aligned_position_errors, rms


def truth_file(root: Path, motion_tsv: Path) -> Path | None:
    """Ground-truth table of a simulated recording, if the dataset has one."""
    ent = bids.parse_entities(motion_tsv)
    path = (root / "derivatives" / "simulation" / f"sub-{ent.get('sub')}" / "motion"
            / f"sub-{ent.get('sub')}_task-{ent.get('task')}_truth.tsv")
    return path if path.exists() else None


def recording_errors(result: tracking.TrackResult, truth: pd.DataFrame) -> dict[str, float]:
    """Paper-style errors of one tracked recording against its truth table.

    Positions: per-axis RMS averaged over x, y, z after one rigid alignment (fitted on the
    wrist and elbow together), in cm; angles: RMS in deg.
    """
    from .metrics import rigid_transform

    est = np.vstack([result.wrist, result.elbow])
    ref = np.vstack([truth[[f"wrist_{a}" for a in "xyz"]].to_numpy(),
                     truth[[f"elbow_{a}" for a in "xyz"]].to_numpy()])
    transform = rigid_transform(est, ref)
    out = {}
    for joint in ("wrist", "elbow", "shoulder"):
        stats = aligned_position_errors(getattr(result, joint),
                                        truth[[f"{joint}_{a}" for a in "xyz"]].to_numpy(),
                                        transform=transform if joint != "shoulder" else
                                        (np.eye(3), np.zeros(3)))
        out[f"{joint}_rms_cm"] = 100 * stats["rms"]
    out["elbow_flexion_rms_deg"] = rms(np.rad2deg(result.elbow_flexion) - truth.elbow_flexion)
    out["forearm_rotation_rms_deg"] = rms(np.rad2deg(result.forearm_rotation)
                                          - truth.forearm_rotation)
    return out


def summarise_dataset(root: Path, methods=tracking.METHODS) -> pd.DataFrame:
    """Track all IMU recordings of a dataset with each method; one row per task and method.

    Rows carry the mean over subjects of :func:`recording_errors` (truth needed; recordings
    without truth are tracked and counted, their errors left empty).
    """
    root = Path(root)
    files = bids.find_recordings(root, tracking_system="imu")
    if not files:
        raise ArmtrackError(root, "no IMU recordings (*_tracksys-imu_motion.tsv) found")
    participants = bids.read_participants(root)
    rows = []
    for path in files:
        ent = bids.parse_entities(path)
        subject = ent.get("sub")
        if subject not in participants.index:
            raise ArmtrackError(root / "participants.tsv", f"no row for sub-{subject}")
        recording = bids.read_motion(path)
        truth_path = truth_file(root, path)
        truth = pd.read_csv(truth_path, sep="\t") if truth_path else None
        for method in methods:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ArmtrackWarning)
                result = tracking.track(recording, participants.loc[subject, "upper_arm_length"],
                                        participants.loc[subject, "forearm_length"], method)
            row = {"task": ent.get("task"), "method": method, "subject": subject}
            if truth is not None:
                row.update(recording_errors(result, truth))
            rows.append(row)
    table = pd.DataFrame(rows)
    numeric = [c for c in table.columns if c not in ("task", "method", "subject")]
    summary = table.groupby(["task", "method"], sort=True)[numeric].mean().reset_index()
    summary.insert(2, "subjects", table.groupby(["task", "method"], sort=True).size().to_numpy())
    return summary
