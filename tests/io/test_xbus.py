"""Xbus protocol against real captures of an Xsens MTi-G-710 (../shared/data/xbus)."""

import struct

import numpy as np
import numpy.testing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armtrack.io import xbus
from tests.conftest import shared


def parse_golden(path):
    """The Go library's decoding: blocks of ``Name:`` then ``  X:value`` or ``  value``."""
    packets, current, name = [], None, None
    for line in path.read_text().splitlines():
        if not line.strip():
            if current:
                packets.append(current)
            current = None
            continue
        if current is None:
            current = {}
        if not line.startswith(" "):
            name = line.rstrip(":")
            current[name] = []
        else:
            text = line.strip()
            current[name].append(text.split(":", 1)[1] if ":" in text and name not in (
                "UTCTime",) else text)
    if current:
        packets.append(current)
    return packets


@pytest.mark.parametrize("capture", ["capture1", "capture5"])
def test_decoding_matches_golden(capture):
    raw = shared("xbus", capture, "output.bin").read_bytes()
    golden = parse_golden(shared("xbus", capture, "output.golden"))
    parser = xbus.XbusParser()
    messages = [m for m in parser.feed(raw) if m.mid == xbus.MID["MTData2"]]
    assert parser.checksum_errors == 0
    assert len(messages) == len(golden) == 100
    compared = 0
    for message, expected in zip(messages, golden, strict=True):
        items = xbus.decode_mtdata2(message.payload)
        names = {xbus.field_name(i): q for q, i in items.ids.items()}
        assert items.intact
        # every item the device sent is one of the vocabulary's, under the Go library's name
        assert set(expected) == set(names), set(expected) ^ set(names)
        for golden_name, values in expected.items():
            value = items[names[golden_name]]
            if isinstance(value, bytes):  # kept as they are (GNSS records)
                assert len(value) == xbus.ITEMS[items.ids[names[golden_name]] & 0xFFF0].size \
                    or xbus.ITEMS[items.ids[names[golden_name]] & 0xFFF0].kind == "variable"
                continue
            if golden_name == "StatusWord":
                assert format(value, "032b") == values[0]
            elif golden_name == "UTCTime":
                assert f"{value['year']}-{value['month']:02d}" in values[0]
            elif isinstance(value, (int, np.integer)):
                assert value == int(values[0]), golden_name
            else:
                npt.assert_allclose(value, [float(v) for v in values], rtol=1e-07, atol=1e-08, err_msg=golden_name)
            compared += 1
    assert compared > 800


def test_frames_match_golden_messages():
    raw = shared("xbus", "capture1", "output.bin").read_bytes()
    lines = shared("xbus", "capture1", "messages.golden").read_text().split()
    frames = [m.raw.hex() for m in xbus.XbusParser().feed(raw)]
    assert frames[: len(lines)] == lines[: len(frames)]


def test_output_configuration_golden():
    payload = shared("xbus", "capture1", "outputconfig.bin").read_bytes()
    pairs = xbus.parse_output_configuration(payload)
    text = shared("xbus", "capture1", "outputconfig.golden").read_text()
    assert pairs[0] == (0x1020, 0xFFFF) and "PacketCounter" in text
    assert xbus.output_configuration(pairs) == payload


def test_encode_extended_and_checksum():
    small = xbus.encode(0x36, b"\x01\x02")
    assert small[:4] == bytes([0xFA, 0xFF, 0x36, 2]) and sum(small[1:]) % 256 == 0
    big = xbus.encode(0x36, bytes(300))
    assert big[3] == 0xFF and (big[4] << 8 | big[5]) == 300 and sum(big[1:]) % 256 == 0
    back = xbus.XbusParser().feed(big)
    assert len(back) == 1 and back[0].payload == bytes(300)


def test_fixed_point_and_float64_formats():
    value = -2.71828
    fp1220 = struct.pack(">i", int(round(value * 2**20)))
    fp1632 = struct.pack(">Ih", int(round((value - np.floor(value)) * 2**32)), int(np.floor(value)))
    payload = b"".join([
        struct.pack(">HB", 0x4021, 12) + fp1220 * 3,
        struct.pack(">HB", 0x4022, 18) + fp1632 * 3,
        struct.pack(">HB", 0x8023, 24) + struct.pack(">3d", 1.5, -2.5, 3.25),
        struct.pack(">HB", 0x9999, 2) + b"\x00\x00",  # unknown: skipped by its size
        struct.pack(">HB", 0x1020, 2) + struct.pack(">H", 7),
    ])
    items = xbus.decode_mtdata2(payload)
    npt.assert_allclose(items['Acceleration'], value, rtol=1e-05, atol=1e-06)  # last of the two acc items
    npt.assert_allclose(items['RateOfTurn'], [1.5, -2.5, 3.25], rtol=1e-05, atol=1e-08)
    assert items["PacketCounter"] == 7 and 0x9999 in items.unknown and items.intact
    only_1220 = xbus.decode_mtdata2(payload[:15])
    npt.assert_allclose(only_1220['Acceleration'], value, rtol=1e-05, atol=1e-06)


def test_legacy_mtdata():
    floats = np.arange(9, dtype=float) / 4
    payload = struct.pack(">9f", *floats) + struct.pack(">H", 513)
    out = xbus.decode_mtdata(payload)
    npt.assert_allclose(out['acc'], floats[:3], rtol=1e-05, atol=1e-08)
    assert out['sample_counter'] == 513
    with_quat = struct.pack(">13f", *range(13))
    out = xbus.decode_mtdata(with_quat, orientation="quaternion")
    npt.assert_allclose(out['orientation'], [9, 10, 11, 12], rtol=1e-05, atol=1e-08)
    assert 'sample_counter' not in out
    with pytest.raises(ValueError, match="does not fit"):
        xbus.decode_mtdata(payload[:-3])


frames = st.lists(st.tuples(st.integers(0, 255), st.binary(max_size=300)), min_size=1,
                  max_size=8)


@settings(max_examples=150, deadline=None)
@given(frames, st.lists(st.binary(max_size=40), min_size=9, max_size=9),
       st.lists(st.integers(1, 64), min_size=1, max_size=20))
def test_fuzz_garbage_between_frames_never_loses_a_frame(items, garbage, chunks):
    encoded = [xbus.encode(mid, payload) for mid, payload in items]
    stream = garbage[0]
    for k, frame in enumerate(encoded):
        stream += frame + garbage[k + 1].replace(b"\xfa", b"\x00")
    parser = xbus.XbusParser()
    out, i, k = [], 0, 0
    while i < len(stream):  # arbitrary chunking
        size = chunks[k % len(chunks)]
        out += parser.feed(stream[i:i + size])
        i += size
        k += 1
    out += parser.flush()
    decoded = [(m.mid, m.payload) for m in out]
    expected = list(items)
    # every valid frame comes out, unaltered and in order (garbage may add none: a random
    # frame would need a valid checksum and preamble, which the filtered garbage lacks)
    it = iter(decoded)
    assert all(any(d == e for d in it) for e in expected)


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=600))
def test_fuzz_random_bytes_never_crash(data):
    parser = xbus.XbusParser()
    for message in parser.feed(data):
        assert sum(message.raw[1:]) % 256 == 0
        if message.mid == 0x36:
            xbus.decode_mtdata2(message.payload)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_fuzz_mtdata2_payloads_never_crash(payload):
    items = xbus.decode_mtdata2(payload)
    assert isinstance(items.unknown, list) and isinstance(items.values, dict)


def test_wrong_item_sizes_are_skipped():
    payload = struct.pack(">HB", 0x1020, 1) + b"\x05" + struct.pack(">HB3f", 0x4020, 12, 1, 2, 3)
    items = xbus.decode_mtdata2(payload)
    assert "PacketCounter" not in items and 0x1020 in items.malformed and not items.intact
    npt.assert_allclose(items['Acceleration'], [1, 2, 3], rtol=1e-05, atol=1e-08)


@pytest.mark.parametrize(("data_id", "intact"), [(0x2030, True), (0x2034, True), (0x2038, True),
                                                 (0x203C, False), (0xD01C, False)])
def test_a_coordinate_system_the_protocol_lacks_is_malformed(data_id, intact):
    """ENU (0x0), NED (0x4) and NWU (0x8) in ``id & 0x000C``; 0xC names none."""
    payload = xbus.encode_mtdata2([(data_id, [1.0, 2.0, 3.0])])
    assert xbus.decode_mtdata2(payload).intact is intact


@pytest.mark.parametrize(("name", "data_id", "values", "plausible"), [
    ("EulerAngles", 0x2030, [179.9, -89.0, -180.0], True),
    ("EulerAngles", 0x2030, [4.05e31, 0.0, 0.0], False),
    ("RotationMatrix", 0x2020, [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], True),
    ("RotationMatrix", 0x2020, [1.5, 0, 0, 0, 1.0, 0, 0, 0, 1.0], False)])
def test_orientation_outputs_are_held_to_their_definitions(name, data_id, values, plausible):
    from armtrack.io.xbus_measuring import plausible as is_plausible

    items = xbus.decode_mtdata2(xbus.encode_mtdata2([(data_id, values)]))
    assert name in items and is_plausible(items) is plausible
