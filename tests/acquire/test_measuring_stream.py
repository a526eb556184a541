"""A measuring Xbus stream keeps every intact frame, whatever passes the 8-bit checksum.

A 0xFA inside sample data starts a false frame; when corruption makes its checksum pass
(1 in 256), a parser that believes it swallows the genuine frames it covers.  These
tests build such frames on purpose, fuzz the stream with unfiltered garbage, and replay
minutes of corrupted two-device traffic through the recorder without ports.
"""

import queue
import struct
import time

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from armtrack.acquire.devices import DeviceThread, XbusStream, genuine
from armtrack.acquire.recorder import Recorder
from armtrack.acquire.virtual import Faults, VirtualMTi, compare_sent
from armtrack.io import bids, xbus
from tests.conftest import device_signals

FS = 100.0


def data_frame(counter, acc=(0.1, 0.2, 9.81), bus_id=xbus.MASTER):
    payload = (struct.pack(">HBH", 0x1020, 2, counter & 0xFFFF)
               + struct.pack(">HBI", 0x1060, 4, counter * 100)
               + struct.pack(">HB3f", 0x4020, 12, *acc))
    return xbus.encode(xbus.MID["MTData2"], payload, bus_id=bus_id)


def false_frame(bus_id, mid, length, covered: bytes, reach: int = 10) -> bytes:
    """Bytes that start a frame ``(bus_id, mid, length)`` ending ``reach`` bytes into
    ``covered``, with a checksum that passes: filler, one byte chosen for the checksum."""
    total = 4 + length + 1
    filler_size = total - 4 - reach
    assert filler_size >= 1
    head = bytes([xbus.PREAMBLE, bus_id, mid, length]) + bytes(filler_size)
    inside = head + covered[:total - len(head)]
    fix = (-sum(inside[1:])) & 0xFF
    return head[:-1] + bytes([fix])


@pytest.mark.parametrize("bus_id, mid, length", [
    (0x11, 0xD0, 60),    # as found in a 10-minute recording: a device behind a master
    (0xFF, 0xD0, 40),    # unknown message
    (0xFF, 0x42, 30),    # Error, but far too long
    (0xFF, 0x36, 50),    # MTData2 whose items run into the next frame
])
def test_false_frame_passing_the_checksum_swallows_nothing(bus_id, mid, length):
    genuine_frames = data_frame(7) + data_frame(8) + data_frame(9)
    stream = data_frame(6) + false_frame(bus_id, mid, length, genuine_frames) + genuine_frames
    # a parser that trusts the checksum alone loses a genuine frame here ...
    trusted = [m for m in xbus.XbusParser().feed(stream) if m.mid == 0x36 and m.bus_id == 0xFF]
    assert len(trusted) < 4 or any(not genuine(m) for m in trusted)
    # ... the measuring stream keeps all four, in order, in any chunking
    for size in (1, 7, 64, len(stream)):
        reader = XbusStream(rate=FS)
        samples = []
        for i in range(0, len(stream), size):
            samples += reader.feed(stream[i:i + size], 0.0)
        assert [s.counter for s in samples] == [6, 7, 8, 9]
        assert reader.errors >= 1


def _fed(stream: XbusStream, data: bytes) -> list:
    """Samples of ``data`` as a whole stream (a first frame waits for what follows it)."""
    return stream.feed(data, 0.0) + stream.flush(0.0)


def test_the_stream_takes_only_the_expected_bus():
    frame = data_frame(1, bus_id=3)  # a device behind an Xbus Master
    assert [s.counter for s in _fed(XbusStream(bus_id=3, rate=FS), frame)] == [1]
    assert _fed(XbusStream(rate=FS), frame) == []


frame_values = st.tuples(st.integers(0, 65535),
                         st.lists(st.floats(-100, 100, width=32), min_size=3, max_size=3))
garbage = st.one_of(
    st.binary(max_size=40),                                   # anything, 0xFA included
    st.builds(lambda n, k: data_frame(n)[:k], st.integers(0, 99), st.integers(1, 22)),
    st.builds(lambda b, m, n, tail: bytes([0xFA, b, m, n]) + tail,
              st.sampled_from([0xFF, 0x01, 0x11]), st.integers(0, 255), st.integers(0, 255),
              st.binary(max_size=8)))                        # false frame starts


#: garbage found by the fuzz test below: a false frame at the very start, before the stream
#: has a frame to judge by, whose checksum passes and which runs into the first genuine
#: frame (counter, fine time and acceleration; and one with iTOW and FP12.20 Euler angles)
_FIRST_FRAME_SWALLOWED = [
    b"\xfa\xff6\x1b\x10 \x02\x00\x00\x10`\x04\x00\x00@\xff@ \x0cB",
    b"\xfa\xff6\x1b\x10 \x02\x00\x00\x100\x04\x00\x00\x00\xb5 =\x0c\xff",
    # Euler angles (0x203C: a coordinate system the protocol does not have, and 4e31 deg),
    # the genuine frame followed by a stray byte, so that neither is followed by a frame
    b"\xfa\xff6\x1b\x10 \x02\x00\x00\x10`\x04\x00\x00\x00\x00 <\x0cs\xff",
]


# derandomized: the same 200 cases every run, so that a case found once (added below as an
# example, or as a known limit) does not turn CI red at random; search wider by hand with
# more examples and no derandomizing
@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(frame_values, min_size=1, max_size=8), st.lists(garbage, min_size=9, max_size=9),
       st.lists(st.integers(1, 80), min_size=1, max_size=10))
@example([(45, [0.0, 0.0, 0.0])], [_FIRST_FRAME_SWALLOWED[0]] + [b""] * 8, [1])
@example([(45, [0.0, 0.0, 0.0])], [_FIRST_FRAME_SWALLOWED[1]] + [b""] * 8, [1])
@example([(45, [0.0, 0.0, 0.0]), (46, [1.0, 2.0, 3.0])],
         [_FIRST_FRAME_SWALLOWED[0]] + [b""] * 8, [80])
@example([(578, [0.0, 0.0, 0.0])], [_FIRST_FRAME_SWALLOWED[2], b"\x00"] + [b""] * 7, [1])
# a cut frame on the grid runs into the next one, itself followed by a stray byte
@example([(0, [0.0] * 3), (1, [0.0] * 3), (2, [0.0] * 3), (187, [0.0] * 3)],
         [b""] * 3 + [b"\xfa\xff6\x1b\x10 \x02\x00\x16\x10`\x04\x00\x00\x08\x98@ \x0c=",
                      b"\x00"] + [b""] * 4, [1])
def test_fuzz_measuring_stream_never_loses_or_alters_a_frame(values, junk, chunks):
    # a measuring device's counter only advances (packets may be missing)
    values = sorted({n: acc for n, acc in values}.items())
    frames = [data_frame(n, acc) for n, acc in values]
    stream = junk[0] + b"".join(f + junk[k + 1] for k, f in enumerate(frames))
    reader = XbusStream(rate=FS)
    out, i, k = [], 0, 0
    while i < len(stream):
        out += reader.feed(stream[i:i + chunks[k % len(chunks)]], 0.0)
        i += chunks[k % len(chunks)]
        k += 1
    out += reader.flush(0.0)
    # (a false frame without acceleration may add a sample without it)
    got = [(s.counter, tuple(np.float32(s.acc))) for s in out if s.acc is not None]
    expected = [(n, tuple(np.float32(acc))) for n, acc in values]
    it = iter(got)  # every frame, unaltered and in order (garbage may add a rare extra)
    assert all(any(g == e for g in it) for e in expected)


#: frames 0 and 1, then frame 98 cut after 21 bytes (its counter and fine time on the grid),
#: whose checksum with the next frame's first 11 bytes passes, then frame 12656
_TRUNCATED = b"\xfa\xff6\x1b\x10 \x02\x00b\x10`\x04\x00\x00&H@ \x0c="


def _truncated_stream() -> bytes:
    return (data_frame(0, (0, 0, 0)) + data_frame(1, (0, 0, 0)) + _TRUNCATED
            + data_frame(12656, (0, 0, 0)))


def test_the_truncated_frame_runs_into_the_next_and_passes_the_checksum():
    stream, start = _truncated_stream(), 2 * len(data_frame(0))
    false = stream[start:start + 4 + _TRUNCATED[3] + 1]
    assert false.startswith(_TRUNCATED) and sum(false[1:]) & 0xFF == 0
    assert stream.find(data_frame(12656, (0, 0, 0))) < start + len(false)  # covered


@pytest.mark.parametrize("size", [1, 7, 200])
def test_a_truncated_frame_passing_the_checksum_swallows_nothing(size):
    """Found by fuzzing: once the stream has a grid to judge by, the cut frame is taken (its
    counter and time lie on the grid), and the frame it ran into, confirmed by what follows
    it, is taken after it (``XbusParser._swallowed``)."""
    stream, reader, samples = _truncated_stream(), XbusStream(rate=FS), []
    for i in range(0, len(stream), size):
        samples += reader.feed(stream[i:i + size], 0.0)
    samples += reader.flush(0.0)
    assert [s.counter for s in samples] == [0, 1, 98, 12656]  # 98: the cut frame's row


class _Port:
    """A pyserial-like port that hands out ``chunks`` then stays silent."""

    def __init__(self, chunks):
        self.chunks = queue.SimpleQueue()
        for c in chunks:
            self.chunks.put(c)

    def read(self, size):
        try:
            return self.chunks.get_nowait()
        except queue.Empty:
            time.sleep(0.005)
            return b""


def test_thread_keeps_frames_held_behind_a_false_start_when_stopped(tmp_path):
    # a false start announcing 200 bytes holds the last two frames back until the end
    stream = data_frame(1) + bytes([0xFA, 0xFF, 0x36, 200]) + data_frame(2) + data_frame(3)
    with open(tmp_path / "raw.bin", "ab") as log:
        thread = DeviceThread("forearm", _Port([stream]), XbusStream(rate=FS), log)
        thread.start()
        time.sleep(0.1)
        thread.stop()
        thread.join(timeout=2)
    counters = []
    while not thread.samples.empty():
        counters.append(thread.samples.get_nowait().counter)
    assert counters == [1, 2, 3]
    assert (tmp_path / "raw.bin").read_bytes() == stream


@pytest.fixture(scope="module")
def long_signals():
    return device_signals("intermittent", FS, seed=3, duration=150.0)


@pytest.mark.parametrize("seed", [0, 1])
def test_replayed_corrupted_minutes_keep_every_intact_packet(tmp_path, long_signals, seed):
    points = ("upper_arm", "forearm")
    samples = int(120 * FS)
    # the layout a recording configures (the full one at 2 % corruption loses nearly all)
    devices = [VirtualMTi(*long_signals[p], FS, seed=seed * 10 + i, counter_start=65000 * i,
                          layout="minimal", faults=Faults(corrupt=0.02, drop=0.01))
               for i, p in enumerate(points)]
    streams = [d.stream_bytes(samples) for d in devices]
    for d in devices:
        d._close()
    recorder = Recorder(tmp_path, "01", "replay", FS, list(points))
    recorder.open()
    readers = [XbusStream(rate=FS) for _ in points]
    rng = np.random.default_rng(seed)
    cursor = [0, 0]
    while any(c < len(s) for c, s in zip(cursor, streams, strict=True)):
        for k, point in enumerate(points):  # uneven pieces, as serial reads deliver them
            piece = int(rng.integers(1, 700))
            data = streams[k][cursor[k]:cursor[k] + piece]
            cursor[k] += piece
            arrival = cursor[k] / len(streams[k]) * samples / FS  # host clock, s
            for sample in readers[k].feed(data, arrival):
                recorder.add(point, sample)
        recorder.commit()
    for point, reader in zip(points, readers, strict=True):
        for sample in reader.flush(0.0):
            recorder.add(point, sample)
    recorder.close()
    recording = bids.read_motion(recorder.motion)
    for d, point in zip(devices, points, strict=True):
        kept = compare_sent(d, recording.points[point].acc)
        intact = sum(not (e["dropped"] or e["corrupted"]) for e in d.sent)
        assert not kept.missing_good, f"{point}: lost intact packets {kept.missing_good[:5]}"
        assert len(kept.shifts) == 1  # one clock
        # the whole span (at 2 % of the bytes, about one 90-byte frame in six arrives intact)
        assert min(kept.found) < 60 and max(kept.found) > samples - 60
        assert len(kept.found) >= intact - 40 > 0.1 * samples
        assert kept.foreign <= 0.01 * samples
