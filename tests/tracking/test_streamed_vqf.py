"""The chunked offline VQF against the vqf package's own ``offlineVQF`` (its reference)."""

import numpy as np
import pytest
import vqf
from numpy.testing import assert_array_less

from armtrack.core.rotations import quat_conjugate, quat_multiply, quat_rotate
from armtrack.simulate.realism import Realism
from armtrack.simulate.session import simulate_task
from armtrack.tracking import pipeline
from armtrack.tracking.streamed_vqf import streamed_offline_vqf

FS = 50.0


def _angle_deg(a, b):
    q = quat_multiply(quat_conjugate(a), b)
    return np.rad2deg(2 * np.arccos(np.clip(np.abs(q[:, 0]), 0, 1)))


@pytest.fixture(scope="module")
def sensor():
    """A realistic forearm sensor (bias walk, field gradient, soft tissue), 2 min."""
    session = simulate_task("circle", fs=FS, seed=5, duration=120.0, optical=False,
                            realism=Realism.realistic())
    acc, gyr, mag, _ = pipeline.sensor_arrays(session.imu.points["forearm"], FS, "sim")
    return tuple(np.ascontiguousarray(x) for x in (gyr, acc, mag))


def _disturbed(mag):
    """The field bent by a nearby iron object for 20 s (VQF's rejection must engage)."""
    out = mag.copy()
    out[2000:3000] += np.array([25.0, -10.0, 15.0])
    return out


def _facing_south(gyr, acc, mag):
    """The field as the sensor would read it with magnetic north turned so that VQF's
    heading correction sits at 180 deg: it then crosses +-180 deg (the filter's wrap)."""
    reference = vqf.offlineVQF(gyr, acc, mag, 1.0 / FS)
    world = reference["quat9D"]
    offset = float(np.median(reference["delta"]))
    for turn_angle in (offset - np.pi, np.pi - offset):
        turn = np.array([np.cos(turn_angle / 2), 0.0, 0.0, np.sin(turn_angle / 2)])
        turned = quat_rotate(quat_conjugate(world), quat_rotate(turn, quat_rotate(world, mag)))
        delta = np.rad2deg(vqf.offlineVQF(gyr, acc, turned, 1.0 / FS)["delta"])
        if (delta > 175).any() and (delta < -175).any():
            return turned
    raise AssertionError("could not turn the heading onto 180 deg")


@pytest.mark.parametrize("variant", ["9D", "6D", "disturbed field", "facing south"])
@pytest.mark.parametrize("chunk_rows", [997, 4096])
def test_equals_vqf_offline(sensor, variant, chunk_rows):
    gyr, acc, mag = sensor
    if variant == "6D":
        mag = None
    elif variant == "disturbed field":
        mag = _disturbed(mag)
    elif variant == "facing south":
        mag = _facing_south(gyr, acc, mag)
    reference = vqf.offlineVQF(np.ascontiguousarray(gyr), np.ascontiguousarray(acc),
                               None if mag is None else np.ascontiguousarray(mag), 1.0 / FS)
    expected = reference["quat9D" if mag is not None else "quat6D"]
    if variant == "disturbed field":
        assert reference["magDistDetected"].any(), "the disturbance must engage rejection"
    out = np.full((len(gyr), 4), np.nan)

    def read(rows):
        return gyr[rows], acc[rows], None if mag is None else mag[rows]

    def write(first, quats):
        out[first:first + len(quats)] = quats

    streamed_offline_vqf(read, slice(0, len(gyr)), FS, write, chunk_rows=chunk_rows)
    assert np.isfinite(out).all()
    assert_array_less(_angle_deg(out, expected), 1e-4)


def test_runs_over_a_stretch_of_rows(sensor):
    """Rows are addressed absolutely: a stretch in the middle gives that stretch's VQF."""
    gyr, acc, mag = sensor
    rows = slice(1500, 4700)
    reference = vqf.offlineVQF(*(np.ascontiguousarray(x[rows]) for x in (gyr, acc, mag)),
                               1.0 / FS)["quat9D"]
    out = np.full((len(gyr), 4), np.nan)

    def write(first, quats):
        out[first:first + len(quats)] = quats

    streamed_offline_vqf(lambda r: (gyr[r], acc[r], mag[r]), rows, FS, write, chunk_rows=1000)
    assert np.isnan(out[:rows.start]).all() and np.isnan(out[rows.stop:]).all()
    assert_array_less(_angle_deg(out[rows], reference), 1e-4)


@pytest.mark.parametrize("fs", [125.0, 150.0])
def test_equals_vqf_offline_where_sample_periods_do_not_add_up(fs):
    """VQF counts a magnetic rejection's time one sample period at a time; at 125 and 150 Hz
    that running sum and the product of periods end a rejection a sample apart (0.017 deg
    once, before the chunked filter kept the running sum too).  The realistic room's
    field gradient engages the rejection."""
    session = simulate_task("shrugging", fs=fs, seed=1, duration=120.0, optical=False,
                            realism=Realism.realistic())
    acc, gyr, mag, _ = pipeline.sensor_arrays(session.imu.points["forearm"], fs, "sim")
    gyr, acc, mag = (np.ascontiguousarray(x) for x in (gyr, acc, mag))
    reference = vqf.offlineVQF(gyr, acc, mag, 1.0 / fs)
    assert reference["magDistDetected"].any(), "the rejection must engage"
    out = np.full((len(gyr), 4), np.nan)

    def write(first, quats):
        out[first:first + len(quats)] = quats

    streamed_offline_vqf(lambda r: (gyr[r], acc[r], mag[r]), slice(0, len(gyr)), fs, write,
                         chunk_rows=4096)
    assert_array_less(_angle_deg(out, reference["quat9D"]), 1e-4)
