"""The shoulder smoother's own rate (armtrack.tracking.smoother_rate)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from armtrack.tracking import smoother_rate


@pytest.mark.parametrize("fs, step", [(25.0, 1), (60.0, 1), (74.9, 1), (75.0, 2), (99.0, 2),
                                      (100.0, 2), (120.0, 2), (200.0, 4), (1000.0, 20)])
def test_step_keeps_the_smoother_within_1_5_x_of_50_hz(fs, step):
    assert smoother_rate.smoother_step(fs) == step
    assert fs / step < 1.5 * smoother_rate.SMOOTHER_RATE
    assert fs / step >= smoother_rate.SMOOTHER_RATE / 1.5 or step == 1


@pytest.mark.parametrize("step", [2, 3, 4])
def test_centred_means_are_the_centred_window_of_each_kept_row(step):
    rng = np.random.default_rng(step)
    values = rng.normal(size=(23, 2))
    means = smoother_rate.centred_means(values, step)
    assert means.shape == (smoother_rate.smoother_rows(23, step), 2)
    half = step // 2
    for j, row in enumerate(range(0, 23, step)):
        # the window written out: rows beyond the ends count as the end rows
        window = [values[min(max(row + k, 0), 22)] for k in range(-half, half + 1)]
        weights = np.ones(len(window))
        if step % 2 == 0:
            weights[[0, -1]] = 0.5
        assert_allclose(means[j], np.average(window, axis=0, weights=weights), rtol=1e-12)


def test_centred_means_keep_a_line_and_its_timing():
    """A rate that changes linearly means, at each kept row, its value there."""
    line = np.arange(40, dtype=float)[:, None] * [1.0, -2.0]
    means = smoother_rate.centred_means(line, 4)
    assert_allclose(means[1:-1], line[4:36:4], rtol=1e-12)


def test_back_at_every_row_exact_at_kept_rows_linear_between_held_after():
    small = np.array([[0.0], [2.0], [6.0]])
    out = smoother_rate.at_recording_rate(small, 2, 6)
    assert_allclose(out[:, 0], [0.0, 1.0, 2.0, 4.0, 6.0, 6.0])
    flags = smoother_rate.at_recording_rate(np.array([True, False, True]), 2, 6)
    assert_array_equal(flags, [True, True, False, False, True, True])  # the row at or before
    one_d = smoother_rate.at_recording_rate(np.array([1.0, 3.0]), 4, 6)
    assert_allclose(one_d, [1.0, 1.5, 2.0, 2.5, 3.0, 3.0])


def test_step_one_changes_nothing():
    values = np.arange(12.0).reshape(6, 2)
    assert smoother_rate.centred_means(values, 1) is values
    assert smoother_rate.at_recording_rate(values, 1, 6) is values
    assert smoother_rate.start_rows(50, 1) == 50
    assert smoother_rate.start_rows(50, 4) == 13  # rows 0, 4, ..., 48 lie in the start
