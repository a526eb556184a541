"""Real MTi-G-710 bytes (../shared/data/xbus) through the live decoding path and through
``armtrack import xbus``; the virtual device against the captures' layout."""

import contextlib
import json

import numpy as np
import numpy.testing as npt
import pytest

from armtrack.acquire.devices import XbusStream
from armtrack.acquire.virtual import VirtualMTi
from armtrack.cli import main
from armtrack.io import bids, xbus
from armtrack.io.xbus_measuring import SAMPLED
from tests.conftest import device_signals, shared
from tests.io.test_xbus import parse_golden

CAPTURES = ["capture1", "capture5"]


def _golden_data_packets(capture):
    """Golden packets that carry a sampled quantity (the rest are GNSS event packets)."""
    names = {spec.name for q, spec in xbus.ITEMS.items() if q in SAMPLED}
    return [p for p in parse_golden(shared("xbus", capture, "output.golden"))
            if any(key.split("(")[0] in names for key in p)]


def _golden_vector(packet, name):
    for key, values in packet.items():
        if key.split("(")[0] == name:
            return np.array([float(v) for v in values])
    return None


@pytest.mark.parametrize("capture", CAPTURES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_data_frame_of_a_real_capture_is_kept(capture, seed):
    raw = shared("xbus", capture, "output.bin").read_bytes()
    golden = _golden_data_packets(capture)
    stream, samples, rng, i = XbusStream(), [], np.random.default_rng(seed), 0
    while i < len(raw):  # uneven pieces, as serial reads deliver them
        piece = int(rng.integers(1, 300))
        samples += stream.feed(raw[i:i + piece], 0.0)
        i += piece
    samples += stream.flush(0.0)
    assert len(samples) == len(golden)
    assert sum(stream.check.refused.values()) == 0, stream.check.refused
    for sample, packet in zip(samples, golden, strict=True):
        assert sample.counter == int(packet["PacketCounter"][0])
        for value, name in ((sample.acc, "Acceleration"), (sample.gyr, "RateOfTurn"),
                            (sample.mag, "MagneticField")):
            expected = _golden_vector(packet, name)
            if expected is None:
                assert value is None
            else:
                npt.assert_allclose(value, expected, rtol=0, atol=1e-5, err_msg=name)


def test_import_xbus_writes_bids_from_the_captures(tmp_path, capsys):
    logs = [shared("xbus", c, "output.bin") for c in CAPTURES]
    out = tmp_path / "ds"
    with pytest.warns(UserWarning, match="never overlap"):
        code = main(["import", "xbus", *map(str, logs), "--out", str(out), "--subject", "03",
                     "--task", "capture", "--arm", "left"])
    assert code == 0
    path = bids.motion_path(out, "03", "capture", "imu")
    recording = bids.read_motion(path)
    assert recording.metadata["TrackedArm"] == "left"
    acc = recording.points["upper_arm"].acc
    golden = [_golden_vector(p, "Acceleration") for p in _golden_data_packets("capture1")]
    rows = acc[np.all(np.isfinite(acc), axis=1)]
    npt.assert_allclose(rows, np.array(golden), rtol=0, atol=1e-5)
    mag = recording.points["forearm"].mag
    golden_mag = [_golden_vector(p, "MagneticField") for p in _golden_data_packets("capture5")]
    golden_mag = np.array([g for g in golden_mag if g is not None])
    npt.assert_allclose(mag[np.all(np.isfinite(mag), axis=1)], golden_mag, rtol=0, atol=1e-5)
    raw_copy = out / "sourcedata" / "sub-03" / "motion"
    assert sorted(p.read_bytes() for p in raw_copy.glob("*_raw.bin")) == sorted(
        p.read_bytes() for p in logs)  # the raw bytes, byte for byte
    capsys.readouterr()
    # never overwritten
    code = main(["import", "xbus", *map(str, logs), "--out", str(out), "--subject", "03",
                 "--task", "capture"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "never overwritten" in err and err.count("\n") == 0


def test_import_xbus_truncated_and_foreign_files(tmp_path, capsys):
    raw = shared("xbus", "capture1", "output.bin").read_bytes()
    cut = tmp_path / "cut.bin"
    cut.write_bytes(raw[:len(raw) // 2 + 17])  # ends inside a frame
    with pytest.warns(UserWarning, match="ends inside a frame"):
        assert main(["import", "xbus", str(cut), str(cut), "--out", str(tmp_path / "a"),
                     "--task", "cut"]) == 0
    kept = bids.read_motion(bids.motion_path(tmp_path / "a", "01", "cut", "imu"))
    assert np.isfinite(kept.points["upper_arm"].acc).all(axis=1).sum() >= 45
    text = tmp_path / "notes.bin"
    text.write_text("this is a text file, not an Xbus log\n" * 20)
    capsys.readouterr()
    code = main(["import", "xbus", str(text), str(text), "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "notes.bin" in err and "not an Xbus log" in err
    assert err.count("\n") == 0 and not (tmp_path / "b").exists()


def test_the_virtual_device_sends_the_captured_layout():
    golden = {key for p in parse_golden(shared("xbus", "capture1", "output.golden")) for key in p}
    signals = device_signals("reaching", 100.0, seed=1, duration=10.0)
    device = VirtualMTi(*signals["forearm"], 100.0)
    device._close()
    messages = xbus.XbusParser().feed(device.stream_bytes(50))
    names = {xbus.field_name(i) for m in messages for i in xbus.decode_mtdata2(m.payload).ids
             .values()}
    assert golden <= names | {""}  # everything the real device sent ...
    assert names - golden == {"MagneticField(Float32)"}  # ... plus the field we record


@pytest.mark.parametrize("number_format, atol", [(0, 1e-5), (1, 2e-6), (2, 1e-9), (3, 1e-12)])
def test_every_number_format_through_the_stream(number_format, atol):
    signals = device_signals("reaching", 100.0, seed=2, duration=10.0)
    device = VirtualMTi(*signals["upper_arm"], 100.0, number_format=number_format)
    device._close()
    samples = XbusStream().feed(device.stream_bytes(), 0.0)
    assert len(samples) == len(device.acc)
    npt.assert_allclose(np.array([s.acc for s in samples]), device.acc, rtol=1e-7, atol=atol)
    npt.assert_allclose(np.array([s.gyr for s in samples]), device.gyr, rtol=1e-7, atol=atol)


@pytest.mark.parametrize("fs", [25.0, 100.0])
def test_intact_frames_are_never_refused_with_packets_missing(fs):
    signals = device_signals("rotation", fs, seed=3, duration=60.0)
    device = VirtualMTi(*signals["forearm"], fs, counter_start=65000, layout="minimal")
    device._close()
    frames = xbus.XbusParser().feed(device.stream_bytes())
    keep = np.random.default_rng(4).random(len(frames)) > 0.05  # 5 % lost on the way
    stream = XbusStream()
    samples = stream.feed(b"".join(m.raw for m, k in zip(frames, keep, strict=True) if k), 0.0)
    assert len(samples) == keep.sum() and sum(stream.check.refused.values()) == 0


def test_import_xbus_streams_long_logs(tmp_path, monkeypatch):
    """Two 40-s logs read in 2-s rounds (20 rounds, as 3 minutes are in the import's 10-s
    ones: the decoding's per-frame checks make longer logs slow to test): every frame kept,
    values as the devices sent them, and the rows waiting for the other device stay within
    a few rounds (bounded memory)."""
    from armtrack.acquire import replay
    from armtrack.acquire.recorder import Recorder

    fs = 100.0
    monkeypatch.setattr(replay, "ROUND_SECONDS", 2.0)
    logs, sent = [], {}
    signals = device_signals("reaching", fs, seed=7, duration=40.0)
    for k, point in enumerate(("upper_arm", "forearm")):
        device = VirtualMTi(*signals[point], fs, seed=k, time_offset=0.0)
        device._close()
        path = tmp_path / f"{point}.bin"
        path.write_bytes(device.stream_bytes())
        logs.append(path)
        sent[point] = signals[point][0]
    waiting = []
    commit = Recorder.commit

    def counting(self, final=False):
        waiting.append(len(self._pending))
        return commit(self, final)

    monkeypatch.setattr(Recorder, "commit", counting)
    monkeypatch.setattr(replay, "READ_BYTES", 1 << 14)  # many reads per round
    motion = replay.import_xbus(logs, tmp_path / "out", subject="01", task="long")
    recording = bids.read_motion(motion)
    assert recording.n_samples == len(sent["upper_arm"])
    for point, acc in sent.items():
        npt.assert_allclose(recording.points[point].acc, acc, atol=1e-5)
    assert max(waiting) <= 3 * replay.ROUND_SECONDS * fs


@pytest.mark.parametrize("cut", [0, 17])  # whole, or ending inside a frame
def test_first_look_at_a_long_log_reads_its_head_and_tail(tmp_path, monkeypatch, cut):
    """A log longer than its head (here: a 30-frame head read 2 KiB at a time, a 2-KiB tail): the first
    look finds what decoding the whole log finds (rate, first and last times, the bytes
    left incomplete) from the head and the tail, and the import's one pass keeps every
    frame and counts the refused ones."""
    from armtrack.acquire import replay

    signals = device_signals("reaching", 100.0, seed=5, duration=20.0)
    device = VirtualMTi(*signals["forearm"], 100.0)
    device._close()
    raw = device.stream_bytes()
    raw = raw[:len(raw) - cut] if cut else raw
    corrupted = bytearray(raw)
    corrupted[raw.index(b"\xfa\xff", len(raw) // 2) + 10] ^= 0xFF  # a frame refused, mid-log
    path = tmp_path / "log.bin"
    path.write_bytes(bytes(corrupted))
    # the reference: the whole log through one stream
    stream = XbusStream()
    samples = stream.feed(path.read_bytes(), 0.0)
    whole_truncated = stream.parser.pending
    samples += stream.flush(0.0)
    whole_refused = stream.parser.checksum_errors
    monkeypatch.setattr(replay, "RATE_SAMPLES", 30)
    monkeypatch.setattr(replay, "HEAD_BYTES", 2048)
    monkeypatch.setattr(replay, "TAIL_BYTES", 2048)
    decoded = []  # the samples every XbusStream of the first look returned
    feed = XbusStream.feed

    def counting(self, data, host_time):
        out = feed(self, data, host_time)
        decoded.extend(out)
        return out

    monkeypatch.setattr(XbusStream, "feed", counting)
    summary = replay.scan_log(path)
    monkeypatch.setattr(XbusStream, "feed", feed)
    assert len(decoded) < len(samples) / 4  # the middle is left to the import
    timed = [s.device_time for s in samples if s.device_time is not None]
    npt.assert_allclose([summary.first_time, summary.last_time], [timed[0], timed[-1]])
    npt.assert_allclose(summary.rate, replay.packet_rate(samples))
    assert summary.truncated_bytes == whole_truncated
    assert (summary.truncated_bytes > 0) == (cut > 0) and summary.increments
    assert whole_refused >= 1
    # the warning of a log ending inside a frame, found by the tail
    warned = pytest.warns(UserWarning, match="ends inside a frame") if cut else \
        contextlib.nullcontext()
    with warned:
        motion = replay.import_xbus([path], tmp_path / "out", subject="01", task="long",
                                    points=["forearm"])
    recording = bids.read_motion(motion)
    assert np.isfinite(recording.points["forearm"].acc).all(axis=1).sum() == len(samples)
    sidecar = json.loads(bids.sidecar_paths(motion)[1].read_text())
    assert sidecar["ChecksumErrors"]["forearm"] == whole_refused


@pytest.mark.parametrize("layout", ["minimal", "mti-g-710"])
@pytest.mark.parametrize("repeated", [3, 30, 120])
def test_a_frame_sent_twice_is_taken_once(layout, repeated):
    """A packet that arrives twice (the same counter and sample time: a driver or a log
    replay that sends a buffer again) is one sample, not two rows at the same time."""
    signals = device_signals("reaching", 100.0, seed=1, duration=10.0)
    device = VirtualMTi(*signals["forearm"], 100.0, layout=layout)
    device._close()
    frames = [m for m in xbus.XbusParser().feed(device.stream_bytes())
              if m.mid == xbus.MID["MTData2"]]
    sent = frames[:repeated + 1] + frames[repeated:200]
    stream = XbusStream()
    samples = stream.feed(b"".join(m.raw for m in sent), 0.0) + stream.flush(0.0)
    counters = [s.counter for s in samples]
    npt.assert_array_equal(counters, [xbus.decode_mtdata2(m.payload).get("PacketCounter")
                                      for m in frames[:200]])
    assert stream.check.refused["continuity"] == 1


def test_tracking_the_short_captures_says_why_in_one_line(tmp_path, capsys):
    """The captures (under 1 s) imported, then tracked: the refusal is one line naming the
    file, after the arm's warning, with none of numpy's warnings about the sensor whose
    start window holds no sample (it leaked 'Mean of empty slice' four times)."""
    files = [str(shared("xbus", name, "output.bin")) for name in ("capture1", "capture5")]
    assert main(["import", "xbus", *files, "--out", str(tmp_path), "--task", "reaching"]) == 0
    capsys.readouterr()
    import warnings

    recording = bids.motion_path(tmp_path, "01", "reaching", "imu")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["track", str(recording), "--out", str(tmp_path / "t.tsv"),
                     "--upper-arm-length", "0.3", "--forearm-length", "0.26"]) == 2
    said = [str(w.message) for w in caught]
    assert len(said) == 1 and "no arm named" in said[0], said
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].endswith(
        "only 0.96 s of data; tracking needs at least 2 s (the static start)"), lines
    assert not (tmp_path / "t.tsv").exists()


def test_a_start_window_without_a_sample_is_not_still():
    import warnings

    from armtrack.tracking.calibration import start_window

    empty = np.full((50, 3), np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        window = start_window(empty, empty, 25.0)
    assert not window.still and np.isnan(window.gyro_bias).all()
