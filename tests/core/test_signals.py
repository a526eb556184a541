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



@pytest.mark.parametrize("gaps", [[], [(10, 13)], [(10, 13), (100, 120)], [(0, 2)]])
def test_gaps_of_parts_are_filled_as_the_parts_side_by_side(gaps):
    # armtrack.tracking.pipeline.sensor_arrays fills a sensor's triads without stacking them
    fs = 25.0
    rng = np.random.default_rng(4)
    parts = [np.asfortranarray(rng.standard_normal((400, 3))), rng.standard_normal((400, 3)),
             rng.standard_normal((400, 2))]
    for (a, b), part in zip(gaps, parts[1:] + parts[:1], strict=False):
        part[a:b, 1] = np.nan  # a NaN in any part makes the whole row missing
    whole, whole_report = signals.fill_gaps(np.hstack(parts), fs, warn=False)
    filled, report = signals.fill_gaps_of(parts, fs, warn=False)
    npt.assert_array_equal(np.hstack(filled), whole)
    npt.assert_array_equal(report.filled, whole_report.filled)
    assert report.long_gaps == whole_report.long_gaps
    assert all(part.flags.c_contiguous for part in filled)
    # a C-ordered part without a gap to fill is handed back as it is, a copy otherwise
    untouched = not whole_report.filled.any()
    assert [f is p for f, p in zip(filled, parts, strict=True)] == [False, untouched, untouched]
