"""A device's own increments (Xsens DeltaQ, DeltaV): stored, simulated, read from real device
bytes, and fed to orientation estimation."""

import warnings

import numpy as np
import numpy.testing as npt
import pytest

from armtrack.acquire.devices import XbusStream
from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.core.rotations import quat_cumulative_product
from armtrack.io import bids
from armtrack.simulate import simulate_task
from armtrack.tracking import orientation
from armtrack.tracking.pipeline import track
from armtrack.validation.metrics import aligned_position_errors
from tests.conftest import GEOMETRY, shared

L_UA, L_FA = GEOMETRY.upper_arm_length, GEOMETRY.forearm_length


def _session(task="reaching", **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate_task(task, GEOMETRY, optical=False, increments=True, **kw)


def _track(recording, method="armtrack", **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmtrackWarning)
        return track(recording, L_UA, L_FA, method, **kw)


def test_increments_round_trip_through_bids(tmp_path):
    s = _session(duration=10.0)
    path = bids.write_motion(tmp_path / "sub-01_task-x_tracksys-imu_motion.tsv", s.imu)
    channels = (tmp_path / "sub-01_task-x_tracksys-imu_channels.tsv").read_text()
    assert "upper_arm_delta_q_w\tdelta_q_w\tMISC" in channels
    back = bids.read_motion(path)
    for name in ("upper_arm", "forearm"):
        npt.assert_allclose(back.points[name].delta_q, s.imu.points[name].delta_q, atol=1e-11)
        npt.assert_allclose(back.points[name].delta_v, s.imu.points[name].delta_v, atol=1e-11)


def test_noise_free_increments_are_the_motion():
    """The increments compose to the sensor's true orientation, and their rate is the mean
    rate over each period (coning aside)."""
    s = _session("rotation", noise=0.0, fs=25.0)
    fine = _session("rotation", noise=0.0, fs=25.0, sample_timing="interval")
    for name in ("upper_arm", "forearm"):
        truth = s.truth[[f"{name}_q{c}" for c in "wxyz"]].to_numpy()
        composed = quat_cumulative_product(np.vstack([truth[:1],
                                                      s.imu.points[name].delta_q[1:]]))
        npt.assert_allclose(np.abs(np.sum(composed * truth, axis=1)), 1.0, atol=1e-9)
        rate = orientation.rates_from_increments(fine.imu.points[name].delta_q, 25.0)
        npt.assert_allclose(rate, fine.imu.points[name].gyr, atol=1e-3)


def test_increments_are_the_default_and_can_be_declined():
    s = _session()
    assert _track(s.imu).info.increments == "delta-q"
    assert _track(s.imu, increments="rate").info.increments == "rate"
    plain = simulate_task("reaching", GEOMETRY, optical=False, duration=10.0)
    assert _track(plain.imu).info.increments == "rate"
    with pytest.raises(ArmtrackError, match="no DeltaQ channels"):
        _track(plain.imu, increments="delta-q")


def test_plain_vqf_gains_from_increments_on_instant_samples():
    """Instant samples fed as they are lag half a period; the increments are exact over it
    (measured over 5 seeds: wrist 0.19 -> 0.08 cm at 25 Hz)."""
    s = _session()
    truth = s.truth[["wrist_x", "wrist_y", "wrist_z"]].to_numpy()
    errors = {feed: aligned_position_errors(_track(s.imu, "vqf", increments=feed).wrist,
                                            truth)["rms"] for feed in ("rate", "delta-q")}
    assert errors["delta-q"] < 0.6 * errors["rate"]


def test_a_real_mti_reports_its_rate_as_the_mean_over_the_period():
    """Capture 1 (MTi-G-710, 100 Hz) carries both: the rate of each DeltaQ over its period is
    the RateOfTurn of the same frame to float32 precision, so the device's rate of turn is a
    period mean (``interval``) and the two feeds coincide on it."""
    raw = (shared("xbus", "capture1") / "output.bin").read_bytes()
    stream = XbusStream()
    samples = [s for s in stream.feed(raw, 0.0) + stream.flush(0.0)
               if s.delta_q is not None and s.gyr is not None]
    assert len(samples) > 90
    delta_q = np.array([s.delta_q for s in samples])
    rates = np.array([s.gyr for s in samples])
    npt.assert_allclose(orientation.rates_from_increments(delta_q, 100.0), rates, atol=2e-6)
    assert np.abs(rates).max() > 1e-3  # a live sensor's noise, not zeros compared
