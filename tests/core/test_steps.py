"""StepCounts (armtrack.core.steps): the median of a series' steps from their counts,
given a block at a time, against numpy's median of every step."""

import numpy as np
import numpy.testing as npt
import pytest

from armtrack.core.steps import StepCounts


@pytest.mark.parametrize("rows, block", [(2, 1), (241, 50), (240, 7), (1000, 1000)])
def test_median_of_counted_steps_equals_numpy(rows, block):
    rng = np.random.default_rng(rows)
    # a 100-Hz clock written with 6 decimals, jittering in its last digit
    time = np.round(np.arange(rows) / 100.0 + rng.integers(-2, 3, rows) * 1e-6, 6)
    steps = StepCounts()
    found = [steps.add(time[k:k + block]) for k in range(0, rows, block)]
    npt.assert_array_equal(np.concatenate(found), np.diff(time))
    assert steps.total == rows - 1
    assert steps.median() == np.median(np.diff(time))


def test_a_days_clock_has_a_few_distinct_steps():
    """24 h of a 100-Hz clock as a table writes it (6 decimals): 25 distinct steps (the
    rounding of the time's last bits, binade by binade), not one per row."""
    time = np.round(np.arange(8_640_000) / 100.0, 6)
    steps = StepCounts()
    for k in range(0, len(time), 1 << 20):
        steps.add(time[k:k + (1 << 20)])
    assert len(steps.counts) < 50 and steps.total == len(time) - 1
    assert steps.median() == np.median(np.diff(time))


def test_no_step_has_no_median():
    steps = StepCounts()
    steps.add(np.array([1.0]))
    assert steps.total == 0 and np.isnan(steps.median())
