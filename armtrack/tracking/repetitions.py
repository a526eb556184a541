"""Range of motion per repetition, from the IMUs alone.

A recording at home has no optical reference, but a clinician still asks how far the arm
moved in each repetition, and whether that changed over the session (fatigue, a learning
effect).  The repetitions are cut by the same rule that cuts an optical reference's for
validation (:func:`armtrack.core.cycles.movement_cycles`), here on the tracked wrist path
and elbow angles; each repetition's range of motion is then that of the recording
(:func:`armtrack.tracking.range_of_motion.arm_range_of_motion`) over its samples, so that
the ranges the validation compares with the markers' (``range_of_motion.tsv``) are the ones
a recording without markers gets.

As for the whole recording, the arc holds up better than its ends: a strap's tilt moves
both extremes alike (``reports/benchmarks.md``, "Range of motion"), and forearm rotation's
arc is the skin's, about a tenth short of the bones'.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from armtrack.core.cycles import movement_cycles
from armtrack.tracking.calibration import START_DURATION
from armtrack.tracking.range_of_motion import ANGLE_NAMES, AngleRange, arm_range_of_motion

#: columns of a track table's repetitions TSV (:meth:`Repetitions.table`): times in s on the
#: recording's clock, angles in deg
REPETITION_COLUMNS = ["repetition", "start", "stop", "angle", "least", "greatest", "range"]
#: why no repetition was cut, for a reader
NO_REPETITIONS = ("no regular repetitions: neither the wrist path (2 cm or more) nor an elbow "
                  "angle (30 deg or more) rises and falls at a steady period")
#: s; by default a longer recording is not cut into repetitions (:func:`cut_by_default`)
MAX_SESSION_DURATION = 30 * 60.0
#: why a recording longer than :data:`MAX_SESSION_DURATION` was not cut
LONG_RECORDING = ("not cut: the recording is longer than 30 min (a session of exercises is "
                  "shorter; `armtrack track --repetitions on` cuts it)")


@dataclass(frozen=True)
class Repetition:
    """One repetition of a movement.

    Attributes
    ----------
    start, stop : int
        Its first sample and one past its last.
    start_time, stop_time : float
        s, the times of ``start`` and of ``stop - 1``.
    ranges : list of AngleRange
        Each angle's extremes over the repetition, rad, in the order of
        :data:`armtrack.tracking.range_of_motion.ANGLE_NAMES`.
    """

    start: int
    stop: int
    start_time: float
    stop_time: float
    ranges: list[AngleRange]


@dataclass(frozen=True)
class Repetitions:
    """The repetitions of a recording and what cut them.

    Attributes
    ----------
    signal : str or None
        What cut them (``"wrist"``, ``"wrist, working part, direction 1"``,
        ``"forearm_rotation"``, ``"elbow_flexion"``); None where none were found.
    items : list of Repetition
        In order; empty where none were found.
    reason : str, optional
        Why the recording was not cut into repetitions at all (:meth:`not_cut`).
    """

    signal: str | None
    items: list[Repetition]
    reason: str | None = None

    @classmethod
    def not_cut(cls, reason: str) -> Repetitions:
        """No repetitions, since the recording was not cut into them, and why."""
        return cls(None, [], reason)

    @property
    def why(self) -> str:
        """One line for a reader: what cut the repetitions, or why there are none."""
        if self.reason is not None:
            return self.reason
        if not self.items:
            return NO_REPETITIONS
        return f"{len(self.items)} repetitions, cut on the tracked {self.signal.replace('_', ' ')}"

    def angles(self) -> list[str]:
        """The angles with a range in at least one repetition (the shoulder's plane of
        elevation and axial rotation have none where the arm is never raised 20 deg)."""
        return [name for k, name in enumerate(ANGLE_NAMES)
                if any(np.isfinite(r.ranges[k].extent) for r in self.items)]

    def table(self) -> pd.DataFrame:
        """One row per repetition and angle (:data:`REPETITION_COLUMNS`): times in s, the
        angle's least and greatest value and its range in deg; angles without a range in
        any repetition left out."""
        kept = set(self.angles())
        rows = [{"repetition": n, "start": r.start_time, "stop": r.stop_time,
                 "angle": a.angle, "least": np.rad2deg(a.minimum),
                 "greatest": np.rad2deg(a.maximum), "range": np.rad2deg(a.extent)}
                for n, r in enumerate(self.items, start=1) for a in r.ranges
                if a.angle in kept]
        return pd.DataFrame(rows, columns=REPETITION_COLUMNS)

    def record(self) -> dict:
        """What a track table's JSON sidecar says of them: how many, what cut them (or why
        none), and per angle the mean, S.D. (ddof 1; None for one repetition), least and
        greatest of the repetitions' ranges, deg, rounded to 0.1."""
        def degrees(value):
            return round(float(value), 1) if np.isfinite(value) else None

        table = self.table()
        summary = {}
        for angle, rows in table.groupby("angle", sort=False):
            values = rows["range"].to_numpy(dtype=float)
            values = values[np.isfinite(values)]
            summary[angle] = {"MeanRangeDeg": degrees(values.mean()),
                              "SDRangeDeg": degrees(values.std(ddof=1)) if len(values) > 1
                              else None,
                              "LeastRangeDeg": degrees(values.min()),
                              "GreatestRangeDeg": degrees(values.max())}
        return {"Count": len(self.items), "CutOn": self.signal, "Why": self.why,
                "RangeOfMotion": summary}


def arm_repetitions(time: np.ndarray, wrist: np.ndarray, elbow_flexion: np.ndarray,
                    forearm_rotation: np.ndarray, shoulder_angles: np.ndarray,
                    fs: float) -> Repetitions:
    """Cut a tracked arm's repetitions and take each one's range of motion.

    Parameters
    ----------
    time : ndarray (N,)
        s.
    wrist : ndarray (N, 3)
        The tracked wrist path, m, in the world frame (any fixed frame serves).
    elbow_flexion, forearm_rotation : ndarray (N,)
        rad.
    shoulder_angles : ndarray (N, 3)
        rad: ISB plane of elevation, elevation, axial rotation.
    fs : float
        Sampling rate, Hz.

    Returns
    -------
    Repetitions
        Empty where no regular repetitions are found (a recording of free movement, a
        posture held).
    """
    time = np.asarray(time, dtype=float)
    shoulder_angles = np.asarray(shoulder_angles, dtype=float)
    angles = {"elbow_flexion": np.rad2deg(elbow_flexion),
              "forearm_rotation": np.rad2deg(forearm_rotation)}
    signal, cycles = movement_cycles(np.asarray(wrist, dtype=float), angles, fs,
                                     int(START_DURATION * fs))
    items = [Repetition(c.start, c.stop, float(time[c.start]), float(time[c.stop - 1]),
                        arm_range_of_motion(elbow_flexion[c], forearm_rotation[c],
                                            shoulder_angles[c]))
             for c in cycles]
    return Repetitions(signal if items else None, items)


def cut_by_default(duration: float, choice: str = "auto") -> bool:
    """Whether a recording of ``duration`` s is cut into repetitions: ``choice`` ``"on"``
    always, ``"off"`` never, ``"auto"`` up to :data:`MAX_SESSION_DURATION` (an hour of
    daily life is no exercise session, and cutting it costs a second of ``track``'s time,
    mostly to import the peak finder)."""
    if choice not in ("auto", "on", "off"):
        raise ValueError(f"repetitions: {choice!r} is none of auto, on, off")
    return choice == "on" or (choice == "auto" and duration <= MAX_SESSION_DURATION)


def not_cut_reason(choice: str) -> str:
    """Why a recording was not cut into repetitions under ``choice`` (of
    :func:`cut_by_default`)."""
    return LONG_RECORDING if choice == "auto" else f"not cut (--repetitions {choice})"
