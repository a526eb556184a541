"""Range of motion per movement cycle: the IMUs' against the optical reference's.

A clinician reads a repetition's range of motion (the arc between an angle's extremes in
that repetition), not its angle at every instant; a constant offset between the systems
(a strap tilted in the flexion plane, the markers' own anatomical offsets) moves both
extremes alike and leaves the range as it was.  So each cycle's range is compared on its
own: the IMUs' range minus the optical range, one difference per cycle, summarised like
any other quantity (:func:`armtrack.validation.agreement.quantity_agreement`, each cycle
a unit of one value, which is the classical Bland & Altman limits over the cycles).

A range is taken over the samples of the cycle where both systems have a value, so that a
gap on one side does not shorten only that side's range; a cycle where fewer than
:data:`MIN_PAIRED_FRACTION` of the samples are paired has no range (NaN): an occluded
marker at a turning point would cut off the optical extreme.

Only the angles a test moves are compared: those whose optical range is
:data:`MIN_MOVED_RANGE` or more in the median cycle.  The range of an angle held still is
the span of the two systems' noise (the optical markers' tracing noise the larger of the
two), which says nothing of a range of motion.

Elbow flexion (0 with the elbow straight) and forearm rotation (relative to the start
pose) stay well inside +-180 deg, so their extremes are plain minima and maxima.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, fields

import numpy as np
import pandas as pd

from armtrack.validation.agreement import AGREEMENT_COLUMNS, difference_rows, quantity_agreement

#: the ``quantity`` of the range rows in ``agreement.tsv`` and ``cycle_differences.tsv``
#: (their ``location`` is the angle)
RANGE_QUANTITY = "range"
#: a cycle's range needs at least this fraction of its samples on both sides
MIN_PAIRED_FRACTION = 0.9
#: deg; an angle is compared where its median cycle's optical range is at least this
MIN_MOVED_RANGE = 10.0
#: columns of ``range_of_motion.tsv``
RANGE_COLUMNS = ["test", "angle", "cycle", "start", "stop", "imu_least", "imu_greatest",
                 "imu_range", "optical_least", "optical_greatest", "optical_range",
                 "difference"]


@dataclass(frozen=True)
class CycleRanges:
    """One angle's extremes in each cycle, on both sides.

    Attributes
    ----------
    angle : str
        Which angle (``"elbow_flexion"``, ``"forearm_rotation"``).
    starts, stops : ndarray of int (k,)
        Each cycle's first sample and one past its last, on the IMU clock.
    imu_least, imu_greatest, optical_least, optical_greatest : ndarray (k,)
        deg; NaN where the cycle has too few paired samples (:data:`MIN_PAIRED_FRACTION`).
    """

    angle: str
    starts: np.ndarray
    stops: np.ndarray
    imu_least: np.ndarray
    imu_greatest: np.ndarray
    optical_least: np.ndarray
    optical_greatest: np.ndarray

    @property
    def imu_range(self) -> np.ndarray:
        """deg (k,), each cycle's arc by the IMUs."""
        return self.imu_greatest - self.imu_least

    @property
    def optical_range(self) -> np.ndarray:
        """deg (k,), each cycle's arc by the optical markers."""
        return self.optical_greatest - self.optical_least

    @property
    def difference(self) -> np.ndarray:
        """deg (k,), IMU range minus optical range."""
        return self.imu_range - self.optical_range

    @classmethod
    def join(cls, parts: list[CycleRanges]) -> CycleRanges:
        """The ranges of consecutive cycles found in parts (of one angle)."""
        arrays = {f.name: np.concatenate([getattr(p, f.name) for p in parts])
                  for f in fields(cls) if f.name != "angle"}
        return cls(parts[0].angle, **arrays)

    def table(self, test: str) -> pd.DataFrame:
        """This angle's rows of ``range_of_motion.tsv`` (:data:`RANGE_COLUMNS`)."""
        return pd.DataFrame({
            "test": test, "angle": self.angle, "cycle": np.arange(1, len(self.starts) + 1),
            "start": self.starts, "stop": self.stops,
            "imu_least": self.imu_least, "imu_greatest": self.imu_greatest,
            "imu_range": self.imu_range, "optical_least": self.optical_least,
            "optical_greatest": self.optical_greatest, "optical_range": self.optical_range,
            "difference": self.difference}, columns=RANGE_COLUMNS)

    def agreement(self, test: str) -> dict:
        """This angle's range row of ``agreement.tsv``: every cycle with a range on both
        sides a unit of one value."""
        ok = np.isfinite(self.difference)
        estimate, reference = self.imu_range[ok], self.optical_range[ok]
        units = [slice(k, k + 1) for k in range(len(estimate))]
        return {"test": test, "location": self.angle, "quantity": RANGE_QUANTITY,
                **quantity_agreement(estimate, reference, units)}

    def differences(self, test: str) -> list[dict]:
        """This angle's range rows of ``cycle_differences.tsv`` (the cycles with a range)."""
        difference = self.difference
        return difference_rows(test, self.angle, RANGE_QUANTITY,
                               difference[np.isfinite(difference)])


def moved(ranges: CycleRanges) -> bool:
    """Whether the test moves this angle: its median cycle's optical range is at least
    :data:`MIN_MOVED_RANGE` deg (False with no ranged cycle)."""
    optical = ranges.optical_range[np.isfinite(ranges.optical_range)]
    return len(optical) > 0 and float(np.median(optical)) >= MIN_MOVED_RANGE


def cycle_ranges(angle: str, estimate: np.ndarray, reference: np.ndarray,
                 cycles: list[slice], offset: int = 0) -> CycleRanges:
    """Each cycle's extremes of one angle on both sides.

    Parameters
    ----------
    angle : str
        The angle's name.
    estimate, reference : ndarray (N,)
        The IMUs' and the optical angle, deg, on the IMU clock; NaN where missing.
    cycles : list of slice
        The cycles, as indices into ``estimate``.
    offset : int
        Added to the cycles' starts and stops in the result (the first sample of a block
        of a longer recording).
    """
    estimate, reference = np.asarray(estimate, dtype=float), np.asarray(reference, dtype=float)
    k = len(cycles)
    extremes = np.full((4, k), np.nan)
    for index, cycle in enumerate(cycles):
        imu, optical = estimate[cycle], reference[cycle]
        paired = np.isfinite(imu) & np.isfinite(optical)
        if len(paired) == 0 or paired.mean() < MIN_PAIRED_FRACTION:
            continue
        imu, optical = imu[paired], optical[paired]
        extremes[:, index] = imu.min(), imu.max(), optical.min(), optical.max()
    starts = np.array([c.start + offset for c in cycles], dtype=int)
    stops = np.array([c.stop + offset for c in cycles], dtype=int)
    return CycleRanges(angle, starts, stops, *extremes)


@dataclass(frozen=True)
class RangeTables:
    """The range of motion of a validation's angles, laid out for its files.

    Attributes
    ----------
    ranges : DataFrame
        ``range_of_motion.tsv``: :data:`RANGE_COLUMNS`, one row per angle and cycle, deg.
    agreement, differences : list of dict
        Rows for ``agreement.tsv`` and ``cycle_differences.tsv`` (quantity
        :data:`RANGE_QUANTITY`).
    """

    ranges: pd.DataFrame
    agreement: list
    differences: list


def range_tables(test: str, per_angle: list[CycleRanges]) -> RangeTables:
    """:class:`RangeTables` of the angles' cycle ranges: of the angles the test moves
    (:data:`MIN_MOVED_RANGE`), none without cycles."""
    per_angle = [r for r in per_angle if moved(r)]
    if not per_angle:
        return RangeTables(pd.DataFrame(columns=RANGE_COLUMNS), [], [])
    with warnings.catch_warnings():  # an angle with fewer than two ranged cycles: NaN rows
        warnings.simplefilter("ignore", RuntimeWarning)
        agreement = [r.agreement(test) for r in per_angle]
    return RangeTables(pd.concat([r.table(test) for r in per_angle], ignore_index=True),
                       [{c: row.get(c, np.nan) for c in AGREEMENT_COLUMNS}
                        for row in agreement],
                       [row for r in per_angle for row in r.differences(test)])
