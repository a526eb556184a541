"""Checks between a device's redundant outputs (armtrack.io.xbus_consistency): a value that
slipped past the checksum is refused, an intact one never, whatever the device's timing."""

import numpy as np
import pytest

from armtrack.acquire.devices import XbusStream
from armtrack.acquire.virtual import VirtualMTi
from armtrack.core.rotations import quat_from_rotvec
from armtrack.io import xbus
from tests.conftest import device_signals

FS = 100.0


@pytest.fixture(scope="module")
def signals():
    return device_signals("intermittent", FS, seed=4, duration=70.0)


def _frames(device, n):
    return [device._encode(k) for k in range(n)]


def _taken(frames):
    stream = XbusStream(rate=FS)
    samples = stream.feed(b"".join(frames), 0.0) + stream.flush(0.0)
    return [s.counter for s in samples], stream


def _with_value(device, index, name, change):
    """Frame ``index`` with one value changed, well formed and with a valid checksum: what
    corruption that the checksum misses leaves."""
    values = []
    for data_id, value in device.values(index):
        if xbus.ITEMS.get(data_id & 0xFFF0) is not None and \
                xbus.ITEMS[data_id & 0xFFF0].name == name:
            value = np.asarray(value, dtype=float) + change
        values.append((data_id, value))
    return xbus.encode(xbus.MID["MTData2"], xbus.encode_mtdata2(values))


@pytest.mark.parametrize("number_format", [0, 1, 2, 3])
@pytest.mark.parametrize("name, change", [
    ("RateOfTurn", np.array([0.0, 2e-3, 0.0])),       # rad/s, 0.1 deg/s
    ("Acceleration", np.array([0.02, 0.0, 0.0])),     # m/s^2
    ("DeltaQ", np.array([0.0, 0.0, 1e-4, 0.0])),      # a turn of 0.01 deg more
    ("MagneticField", np.array([0.0, 0.0, 8.0])),     # field units (uT here)
])
def test_a_value_the_checksum_missed_is_refused(signals, number_format, name, change):
    device = VirtualMTi(*signals["forearm"], FS, layout="minimal", number_format=number_format)
    device._close()
    frames = _frames(device, 3000)
    corrupted = [1000, 1700, 2400]  # after the learning, moving and still
    for k in corrupted:
        frames[k] = _with_value(device, k, name, change)
    taken, stream = _taken(frames)
    assert sorted(set(range(3000)) - set(taken)) == corrupted
    assert stream.check.refused["consistency"] == len(corrupted)


@pytest.mark.parametrize("name, change", [
    ("RateOfTurn", np.array([0.0, 2e-5, 0.0])),      # rad/s, 1e-3 deg/s
    # m/s^2: below the accelerometer's noise (7.7e-3 per sample on the captured MTi), above
    # the noise its DeltaV differs from it by (virtual.DELTA_V_SPREAD)
    ("Acceleration", np.array([5e-3, 0.0, 0.0])),
])
def test_a_change_below_the_noise_is_refused_once_the_sensor_has_moved(signals, name, change):
    """Twins from one integral (the virtual device's rate and DeltaQ, as the captured
    MTi-G-710's, which agree to 1.3e-9 rad/s; its force and DeltaV, to the noise a real
    MTi's differ by): once the sensor has moved, the slope learnt is next to nothing, so a
    corrupted value mid-movement, below the sensor's noise and far below the change between
    frames, is refused (the whole change allowed, it passed)."""
    acc, gyr, mag = signals["forearm"]
    device = VirtualMTi(acc, gyr, mag, FS, layout="minimal")
    device._close()
    frames = _frames(device, 3000)
    moving = 1500 + int(np.argmax(np.linalg.norm(gyr[1500:2500], axis=1)))
    step = np.abs(np.diff((gyr if name == "RateOfTurn" else acc)[moving - 1:moving + 1],
                          axis=0))
    assert step.max() > 20 * np.abs(change).max()  # a change the old allowance let pass
    frames[moving] = _with_value(device, moving, name, change)
    taken, stream = _taken(frames)
    assert sorted(set(range(3000)) - set(taken)) == [moving]
    relation = stream.check.values.relations["rate" if name == "RateOfTurn" else "force"]
    assert relation.slope_settled and relation.slope < 0.01


def test_intact_frames_of_a_device_reporting_instants_are_kept(signals):
    """A device whose rate and specific force are instants and whose increments are
    integrals over the period (the two then differ by about half the change of a period):
    every frame kept, a large corruption still refused."""
    acc, gyr, mag = signals["forearm"]
    device = VirtualMTi(acc, gyr, mag, FS, layout="minimal")
    device._close()
    # the increments of the period ending at each sample (trapezoid of the instants)
    mean_rate = np.vstack([gyr[:1], 0.5 * (gyr[1:] + gyr[:-1])])
    device._delta_q = quat_from_rotvec(mean_rate / FS)
    mean_force = np.vstack([acc[:1], 0.5 * (acc[1:] + acc[:-1])])
    device.acc_increments = mean_force / FS
    for rate_every in (1, 3):  # RateOfTurn in every packet, or configured at a third
        frames = []
        for k in range(3000):
            values = [(data_id, device.acc_increments[k] if data_id & 0xFFF0 == 0x4010
                       else value) for data_id, value in device.values(k)
                      if data_id & 0xFFF0 != 0x8020 or k % rate_every == 0]
            frames.append(xbus.encode(xbus.MID["MTData2"], xbus.encode_mtdata2(values)))
        frames[2001] = _with_value(device, 2001, "Acceleration", np.array([0.5, 0.0, 0.0]))
        taken, stream = _taken(frames)
        assert sorted(set(range(3000)) - set(taken)) == [2001], rate_every
        assert all(r.raised == 0 for r in stream.check.values.relations.values())
        # the slope learnt from the moving frames: the whole change, as before it was
        assert stream.check.values.relations["force"].slope == 1.0


def test_a_field_held_between_slower_updates_keeps_every_frame(signals):
    """A magnetometer at a quarter of the packet rate, its last field repeated meanwhile:
    the field is not judged, every frame kept; the rate is still checked."""
    acc, gyr, mag = signals["forearm"]
    held = mag.copy()
    for k in range(len(held)):
        held[k] = mag[k - k % 4]
    device = VirtualMTi(acc, gyr, held, FS, layout="minimal")
    device._close()
    frames = _frames(device, 3000)
    frames[2500] = _with_value(device, 2500, "RateOfTurn", np.array([0.0, 0.0, 2e-3]))
    taken, stream = _taken(frames)
    assert sorted(set(range(3000)) - set(taken)) == [2500]
    assert stream.check.values.relations["field"].off


def test_a_field_far_off_after_lost_packets_is_refused(signals):
    """A field a frame's nearest taken predecessor (3 periods back) predicts closely is
    refused when off by a corrupted exponent, although the taken frame before that one, 12
    periods back, predicts only gross errors and would let it pass (seen in the corrupted
    replay: a component read as 3e-22 uT)."""
    acc, gyr, mag = signals["forearm"]
    device = VirtualMTi(acc, gyr, mag, FS, layout="minimal")
    device._close()
    frames = _frames(device, 3000)
    corrupted = 1012
    lost = [*range(1001, 1009), 1010, 1011]
    frames[corrupted] = _with_value(device, corrupted, "MagneticField",
                                    np.array([0.0, -mag[corrupted, 1], 0.0]))
    taken, stream = _taken([f for k, f in enumerate(frames) if k not in lost])
    assert sorted(set(range(3000)) - set(taken)) == sorted([*lost, corrupted])
    assert stream.check.values.refused["field"] == 1


def test_a_field_that_passed_after_lost_packets_refuses_none_after_it(signals):
    """A corrupted field right after more than FIELD_GAP lost packets agrees with the only
    prediction there is, a gross one (the turn over the gap is uncertain); it must not vouch
    for itself: the genuine frames after it, which disagree with it, are kept (seen in a
    replay of reaching: 5 intact packets refused so in a device-hour), one grossly off is
    still refused by the frame before the gap, and the first genuine frame after them,
    which disagrees with the corrupted one and agrees with the frame before the gap, shows
    it to be the corrupted one: its sample, held until then, is dropped."""
    from armtrack.io.xbus_consistency import FIELD_GAP

    acc, gyr, mag = signals["forearm"]
    device = VirtualMTi(acc, gyr, mag, FS, layout="minimal")
    device._close()
    frames = _frames(device, 3000)
    lost = list(range(2000, 2001 + FIELD_GAP + 4))
    after = lost[-1] + 1
    frames[after] = _with_value(device, after, "MagneticField", np.array([6.0, 0.0, 0.0]))
    # the frame after it grossly off: the frame before the gap still refuses it
    frames[after + 1] = _with_value(device, after + 1, "MagneticField",
                                    np.array([0.0, 40.0, 0.0]))
    kept = [f for k, f in enumerate(frames) if k not in lost]
    taken, stream = _taken(kept)
    # both corrupted fields refused (the first by the frames either side of it), every
    # genuine one kept
    assert sorted(set(range(3000)) - set(taken)) == [*lost, after, after + 1]
    assert stream.check.values.relations["field"].raised == 0


@pytest.mark.parametrize("lost_after", [0, 13])
def test_a_field_the_frames_either_side_disagree_with_is_refused(signals, lost_after):
    """After more than FIELD_GAP lost packets no close frame vouches for the next ones: a
    corrupted field two packets later disagrees with the one frame before it, which may
    itself be the corrupted one, and is taken with its sample held back; the frame after
    it (the next packet, or one after more lost packets) agrees with that earlier frame
    and not with it, so its sample is dropped.  Every genuine frame is kept, in order."""
    from armtrack.io.xbus_consistency import FIELD_GAP

    acc, gyr, mag = signals["forearm"]
    device = VirtualMTi(acc, gyr, mag, FS, layout="minimal")
    device._close()
    frames = _frames(device, 3000)
    corrupted = 2004 + FIELD_GAP
    lost = [*range(2000, 2002 + FIELD_GAP), 2003 + FIELD_GAP,
            *range(corrupted + 1, corrupted + 1 + lost_after)]
    frames[corrupted] = _with_value(device, corrupted, "MagneticField",
                                    np.array([0.0, 8.0, 0.0]))
    taken, stream = _taken([f for k, f in enumerate(frames) if k not in lost])
    assert taken == sorted(set(range(3000)) - {*lost, corrupted})
    assert stream.check.values.refused["field"] == 1


@pytest.mark.parametrize("layout", ["minimal", "mti-g-710"])
def test_no_intact_frame_is_refuted_across_bursts_of_lost_packets(signals, layout):
    """Bursts of 5 to 40 lost packets while the arm moves: frames after them are doubtful
    (nothing close vouches for them) and each is settled by the frame after it; every
    intact frame is kept, in order."""
    acc, gyr, mag = signals["forearm"]
    device = VirtualMTi(acc, gyr, mag, FS, layout=layout)
    device._close()
    frames = _frames(device, 6000)
    rng = np.random.default_rng(7)
    lost = set()
    for start in rng.choice(np.arange(600, 5900), 60, replace=False):
        lost.update(range(start, start + int(rng.integers(5, 41))))
    taken, stream = _taken([f for k, f in enumerate(frames) if k not in lost])
    assert taken == sorted(set(range(6000)) - lost)
    assert stream.check.values.refused["field"] == 0


def test_a_doubtful_frame_waits_for_the_next_and_is_kept_at_the_end(signals):
    """The first frame after a long gap agrees only with a gross prediction: its sample
    waits for the frame after it, and where the stream ends there it is kept."""
    from armtrack.io.xbus_consistency import FIELD_GAP

    acc, gyr, mag = signals["forearm"]
    device = VirtualMTi(acc, gyr, mag, FS, layout="minimal")
    device._close()
    frames = _frames(device, 2003 + FIELD_GAP)
    stream = XbusStream(rate=FS)
    fed = stream.feed(b"".join(frames[:2000] + frames[-1:]), 0.0)
    assert fed[-1].counter == 1999  # the last frame, after the gap, held back
    assert [s.counter for s in stream.flush(0.0)] == [2002 + FIELD_GAP]


@pytest.mark.parametrize("number_format, change", [(0, 1e-7), (2, 5e-7), (3, 1e-7)])
def test_a_rate_off_by_less_than_a_microradian_per_second_is_refused(signals, number_format,
                                                                     change):
    """RateOfTurn and DeltaQ are twins from one integral: a rate ``change`` rad/s off (1e-7:
    0.000006 deg/s, a corrupted low byte) is refused where the number format resolves the
    twins that finely (FP16.32's DeltaQ: to about 5e-8 rad/s at 100 Hz; FP12.20's to 2e-4,
    so not there)."""
    device = VirtualMTi(*signals["forearm"], FS, layout="minimal", number_format=number_format)
    device._close()
    frames = _frames(device, 3000)
    corrupted = [1000, 1700, 2400]
    for k in corrupted:
        frames[k] = _with_value(device, k, "RateOfTurn", np.array([0.0, 0.0, change]))
    taken, _ = _taken(frames)
    assert sorted(set(range(3000)) - set(taken)) == corrupted


def test_a_real_mtis_rate_twins_refuse_a_tiny_corruption():
    """The captured MTi-G-710's RateOfTurn and DeltaQ agree within 1.3e-9 rad/s: a rate 2e-8
    rad/s off in a frame whose checksum is valid is refused, and every other frame kept."""
    from tests.conftest import shared

    raw = shared("xbus", "capture1", "output.bin").read_bytes()
    messages = [m for m in xbus.XbusParser().feed(raw) if m.mid == xbus.MID["MTData2"]]
    frames, target = [], 80  # after the 50 frames the floor is learnt from
    for k, message in enumerate(messages):
        items = xbus.decode_mtdata2(message.payload)
        if k == target:
            values = [(items.ids[name], np.asarray(value, dtype=float) + [0.0, 2e-8, 0.0]
                       if name == "RateOfTurn" else value)
                      for name, value in items.values.items()]
            frames.append(xbus.encode(xbus.MID["MTData2"], xbus.encode_mtdata2(values),
                                      message.bus_id))
        else:
            frames.append(xbus.encode(xbus.MID["MTData2"], message.payload, message.bus_id))
    stream = XbusStream()
    samples = stream.feed(b"".join(frames), 0.0) + stream.flush(0.0)
    # the frames that carry a sample (the rest are the GNSS receiver's event packets)
    decoded = [xbus.decode_mtdata2(m.payload) for m in messages]
    counters = [d.get("PacketCounter") for d in decoded if d.get("Acceleration") is not None]
    assert decoded[target].get("Acceleration") is not None
    taken = {s.counter for s in samples}
    assert [c for c in counters if c not in taken] == [decoded[target].get("PacketCounter")]
    assert stream.check.refused["consistency"] == 1


def _with_utc(device, index, shift_ns=0, **fields):
    """Frame ``index`` with its UTCTime moved by ``shift_ns`` or its fields replaced, well
    formed and with a valid checksum."""
    values = []
    for data_id, value in device.values(index):
        if data_id & 0xFFF0 == 0x1010:
            value = dict(value, **fields)
            value["ns"] += shift_ns
        values.append((data_id, value))
    return xbus.encode(xbus.MID["MTData2"], xbus.encode_mtdata2(values))


@pytest.mark.parametrize("change", [
    {"shift_ns": 256},           # the nanoseconds' second byte: a quarter microsecond
    {"shift_ns": 16_777_216},    # their first byte
    {"hour": 11},
    {"month": 13},               # a date that does not exist
])
def test_a_utc_time_the_checksum_missed_is_refused(signals, change):
    """UTCTime and SampleTimeFine advance together exactly (the captured MTi-G-710's): a
    UTCTime corrupted in a frame whose checksum is valid is refused, also after lost packets,
    and every intact frame is kept."""
    device = VirtualMTi(*signals["forearm"], FS, layout="mti-g-710")
    device._close()
    frames = _frames(device, 1500)
    corrupted = [300, 800, 1200]
    for k in corrupted:
        frames[k] = _with_utc(device, k, **change)
    lost = set(range(795, 800)) | set(range(1190, 1200))
    kept = [f for k, f in enumerate(frames) if k not in lost]
    taken, stream = _taken(kept)
    assert sorted(set(range(1500)) - lost - set(taken)) == corrupted
    assert stream.check.values.refused["clock"] == len(corrupted)


def test_a_utc_drifting_from_the_fine_time_keeps_every_frame(signals):
    """A UTC that runs 50 ppm fast against the device's fine time (kept by a GNSS receiver,
    not by the device's crystal): the drift is learnt, and every intact frame is kept, also
    across lost packets."""
    device = VirtualMTi(*signals["forearm"], FS, layout="mti-g-710")
    device._close()
    frames = [_with_utc(device, k, shift_ns=int(50e-6 * k / FS * 1e9)) for k in range(1500)]
    lost = set(range(700, 760)) | set(range(1100, 1103))
    taken, stream = _taken([f for k, f in enumerate(frames) if k not in lost])
    assert sorted(taken) == sorted(set(range(1500)) - lost)
    assert stream.check.values.refused["clock"] == 0


def test_a_frame_sent_twice_while_the_clock_learns_is_left_to_the_counter(signals):
    """A frame repeated (same fine time, same UTC) among the first frames the clock's drift is
    learnt from: no time passed between the two, nothing to learn from them (it divided by
    that time and raised); the clock leaves the repeat to the counter, and every frame is
    kept."""
    device = VirtualMTi(*signals["forearm"], FS, layout="mti-g-710")
    device._close()
    frames = _frames(device, 300)
    taken, stream = _taken(frames[:11] + [frames[10]] + frames[11:])
    assert set(taken) == set(range(300))
    assert stream.check.values.refused["clock"] == 0


def test_a_clock_set_anew_loses_at_most_two_frames(signals):
    """A device whose offset to UTC steps (its clock set anew) and stays: the frames after the
    step agree with each other, and the clock is believed again from the third on."""
    device = VirtualMTi(*signals["forearm"], FS, layout="mti-g-710")
    device._close()
    frames = _frames(device, 1000)
    step = 600
    for k in range(step, 1000):
        frames[k] = _with_utc(device, k, shift_ns=3_000_000)
    taken, stream = _taken(frames)
    assert set(range(1000)) - set(taken) == {step, step + 1}
    assert stream.check.values.relations["clock"].raised == 1


@pytest.mark.parametrize("flags", [0x33, 0x30])  # UTC not yet valid; nothing valid
def test_a_utc_not_yet_valid_is_not_judged(signals, flags):
    """Before the UTC is valid a device's UTCTime may stand still, and it jumps when the UTC
    becomes valid (the flags change with it): neither refuses a frame."""
    device = VirtualMTi(*signals["forearm"], FS, layout="mti-g-710")
    device._close()
    frames = _frames(device, 1000)
    for k in range(0, 500):
        frames[k] = _with_utc(device, k, ns=0, second=0, minute=17, flags=flags)
    taken, stream = _taken(frames)
    assert sorted(taken) == list(range(1000))
    assert stream.check.values.refused["clock"] == 0


def test_a_real_mtis_utc_time_refuses_a_corrupted_nanosecond():
    """Capture 5 (no increments: only its clock can say a frame is corrupted): a UTCTime a
    microsecond off in a frame whose checksum is valid is refused, and every other frame
    kept."""
    from tests.conftest import shared

    raw = shared("xbus", "capture5", "output.bin").read_bytes()
    messages = [m for m in xbus.XbusParser().feed(raw) if m.mid == xbus.MID["MTData2"]]
    decoded = [xbus.decode_mtdata2(m.payload) for m in messages]
    target = next(k for k in range(80, len(decoded))
                  if decoded[k].get("MagneticField") is not None)
    frames = []
    for k, (message, items) in enumerate(zip(messages, decoded, strict=True)):
        payload = message.payload
        if k == target:
            payload = xbus.encode_mtdata2(
                [(items.ids[name], dict(value, ns=value["ns"] + 1000)
                  if name == "UTCTime" else value) for name, value in items.values.items()])
        frames.append(xbus.encode(xbus.MID["MTData2"], payload, message.bus_id))
    stream = XbusStream()
    samples = stream.feed(b"".join(frames), 0.0) + stream.flush(0.0)
    counters = [d.get("PacketCounter") for d in decoded if d.get("MagneticField") is not None]
    taken = {s.counter for s in samples}
    assert [c for c in counters if c not in taken] == [decoded[target].get("PacketCounter")]
    assert stream.check.values.refused["clock"] == 1
