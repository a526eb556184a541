"""Filters, resampling and gap filling (armtrack.core.signals)."""


import numpy as np
import numpy.testing as npt
import pytest

from armtrack.core import signals
from armtrack.core.errors import ArmtrackWarning
from tests.conftest import GEOMETRY

L_UA, L_FA = GEOMETRY.upper_arm_length, GEOMETRY.forearm_length




def test_filters_and_gaps():
    fs = 25.0
    t = np.arange(500) / fs
    slow = np.sin(2 * np.pi * 1.0 * t)[:, None]
    fast = 0.5 * np.sin(2 * np.pi * 11.5 * t)[:, None]
    low = signals.lowpass(slow + fast, fs, 10.0)
    npt.assert_array_less(np.abs(low - slow)[50:-50], 0.15)  # 11.5 Hz attenuated, no phase shift at 1 Hz
    biased = slow + 0.3
    high = signals.highpass(biased, fs, 0.05)
    assert abs(high[100:-100].mean()) < 0.05
    x = np.column_stack([t, 2 * t])
    x[10:13] = np.nan
    x[100:120] = np.nan
    with pytest.warns(ArmtrackWarning, match="interpolated 3"):
        filled, report = signals.fill_gaps(x, fs, max_gap=0.2)
    npt.assert_allclose(filled[10:13, 1], 2 * t[10:13], rtol=1e-05, atol=1e-08)
    assert report.filled.sum() == 3 and len(report.segments) == 2
    assert report.long_gaps == [(4.0, 4.8)]


def test_resample_keeps_timing():
    fs_in, fs_out = 200.0, 25.0
    t = np.arange(4000) / fs_in
    x = np.sin(2 * np.pi * 0.7 * t)[:, None]
    y = signals.resample(x, fs_in, fs_out)
    t_out = np.arange(len(y)) / fs_out
    npt.assert_array_less(np.abs(y[10:-10, 0] - np.sin(2 * np.pi * 0.7 * t_out[10:-10])), 0.01)

