"""The steps of a series given a block at a time, counted by value.

A recording's rate is ``1 / median(diff(time))``; a long recording's time column need not
be held to know it: the steps of a clock take few distinct values (its period, its jitter
and the rounding of the time's last bits: 25 over a day of a 100-Hz clock written with 6
decimals), so their counts give the exact median in memory that follows the distinct
values, not the rows.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np


@dataclass
class StepCounts:
    """Counts of a series' steps (``diff`` across the blocks given to :meth:`add`).

    Attributes
    ----------
    counts : Counter
        Step value to how often it occurs.
    last : float or None
        The series' last value so far (the next block's first step starts there).
    """

    counts: Counter = field(default_factory=Counter)
    last: float | None = None

    def add(self, values: np.ndarray) -> np.ndarray:
        """Count the steps of the next block (N,) of the series; returns them (its first
        step is from the previous block's last value, none for the first block)."""
        values = np.asarray(values, dtype=float)
        if len(values) == 0:
            return values
        steps = np.diff(values if self.last is None else np.concatenate([[self.last], values]))
        found, counts = np.unique(steps, return_counts=True)
        self.counts.update(dict(zip(found.tolist(), counts.tolist(), strict=True)))
        self.last = float(values[-1])
        return steps

    @property
    def total(self) -> int:
        """Steps counted."""
        return sum(self.counts.values())

    def median(self) -> float:
        """``np.median`` of every step counted (NaN when there is none): the middle one, or
        the mean of the middle two for an even count."""
        total = self.total
        if total == 0:
            return float("nan")
        wanted = ((total - 1) // 2, total // 2)
        middle, seen = [], 0
        for value, count in sorted(self.counts.items()):
            while len(middle) < 2 and wanted[len(middle)] < seen + count:
                middle.append(value)
            seen += count
        return float((middle[0] + middle[1]) / 2.0)
