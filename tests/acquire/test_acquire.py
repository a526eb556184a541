"""Recording from virtual serial devices on pseudo-terminals, as from hardware, and on
loopback sockets (``socket://`` URLs: how they run on Windows, which has no
pseudo-terminals)."""

import json

import numpy as np
import numpy.testing as npt
import pytest
import serial

from armtrack.acquire.devices import LineFormat, XbusDevice
from armtrack.acquire.recorder import Recorder
from armtrack.acquire.virtual import (
    Faults,
    VirtualLineIMU,
    VirtualMTi,
    compare_sent,
    default_transport,
)
from armtrack.cli import main
from armtrack.core.errors import ArmtrackError
from armtrack.io import bids, xbus
from tests.conftest import device_signals

FS = 100.0
#: both ways a virtual device meets its host (the default where each platform runs);
#: pseudo-terminals only where the platform has them
TRANSPORTS = (pytest.param("pty", marks=pytest.mark.skipif(
    default_transport() != "pty", reason="this platform has no pseudo-terminals")), "socket")


@pytest.fixture(scope="module")
def signals():
    return device_signals("reaching", FS, seed=2, duration=8.0)


def _record(tmp_path, devices, protocol="xbus", duration=3.0, extra=()):
    args = ["acquire", "--protocol", protocol, "--rate", str(FS), "--subject", "01",
            "--task", "reaching", "--out", str(tmp_path), "--duration", str(duration),
            "--quiet", *extra]
    for d in devices:
        args += ["--port", d.port]
    return main(args)


@pytest.mark.slow  # real-time streaming over pseudo-terminals
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_two_virtual_mti_lose_no_good_packet(tmp_path, signals, transport):
    devices = [VirtualMTi(*signals["upper_arm"], FS, counter_start=65500, seed=1,
                          transport=transport),
               VirtualMTi(*signals["forearm"], FS, time_offset=12.3, seed=2,
                          faults=Faults(corrupt=0.01, drop=0.02), transport=transport)]
    for d in devices:
        d.start()
    try:
        assert _record(tmp_path, devices, extra=("--arm", "left")) == 0
    finally:
        for d in devices:
            d.stop()
    path = bids.motion_path(tmp_path, "01", "reaching", "imu")
    rec = bids.read_motion(path)
    assert rec.metadata["TrackedArm"] == "left"
    assert 3.0 * FS <= rec.n_samples <= 3.3 * FS
    placements = [compare_sent(d, rec.points[p].acc)
                  for d, p in zip(devices, ("upper_arm", "forearm"), strict=True)]
    for c in placements:
        assert len(c.shifts) == 1 and not c.missing_good  # one clock, nothing good lost
    corrupted = sum(e["corrupted"] for e in devices[1].sent)
    assert placements[0].foreign == 0 and placements[1].foreign <= 2 + corrupted / 100
    # the devices' clocks (one 12.3 s ahead) are matched to within a sample
    expected = round((devices[1].started_at - devices[0].started_at) * FS)
    relative = next(iter(placements[1].shifts)) - next(iter(placements[0].shifts))
    assert abs(relative + expected) <= 1
    meta = json.loads(path.with_name(path.name.replace("_motion.tsv", "_motion.json")).read_text())
    assert meta["RecordingStatus"] == "complete" and meta["SamplingFrequency"] == FS
    lost = np.isnan(rec.points["forearm"].acc[:, 0]).sum()
    assert meta["MissingSamples"]["forearm"] == lost > 0 and meta["ChecksumErrors"]["forearm"] > 0
    # the intact device misses rows only at the very end (stopped before its last samples
    # arrived); every one of those is counted
    upper_nan = np.flatnonzero(np.isnan(rec.points["upper_arm"].acc[:, 0]))
    assert meta["MissingSamples"]["upper_arm"] == len(upper_nan)
    assert np.all(upper_nan >= rec.n_samples - 10)
    raw = tmp_path / meta["RawLogs"]["upper_arm"]
    frames = xbus.XbusParser().feed(raw.read_bytes())
    # the raw log holds every frame a row was made from (rows past the device's last frame,
    # made by the other device, are NaN for it)
    recorded = int(np.isfinite(rec.points["upper_arm"].acc[:, 0]).sum())
    assert sum(f.mid == 0x36 for f in frames) >= recorded
    # the devices' own increments were configured and recorded with every row
    dq = rec.points["upper_arm"].delta_q
    kept = ~np.isnan(rec.points["upper_arm"].acc[:, 0])
    assert dq is not None and np.isfinite(dq[kept]).all()
    npt.assert_allclose(np.linalg.norm(dq[kept], axis=1), 1.0, atol=1e-6)
    # DeltaV over the period is the acceleration, but for the little noise a real MTi's
    # increments differ by (virtual.DELTA_V_SPREAD: at most 1.8e-4 m/s^2 S.D.)
    npt.assert_allclose(rec.points["upper_arm"].delta_v[kept] * FS,
                        rec.points["upper_arm"].acc[kept], atol=1.5e-3)


def test_existing_recording_is_never_overwritten(tmp_path):
    rec = Recorder(tmp_path, "01", "reaching", FS, ["upper_arm", "forearm"])
    rec.open()
    rec.close()
    before = rec.motion.read_bytes()
    with pytest.raises(ArmtrackError, match="never overwritten"):
        Recorder(tmp_path, "01", "reaching", FS, ["upper_arm", "forearm"])
    assert rec.motion.read_bytes() == before


@pytest.mark.slow  # real-time streaming over pseudo-terminals
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_unplugged_device_leaves_valid_files(tmp_path, signals, transport):
    devices = [VirtualMTi(*signals["upper_arm"], FS, seed=3, transport=transport),
               VirtualMTi(*signals["forearm"], FS, seed=4, faults=Faults(disconnect_at=1.5),
                          transport=transport)]
    for d in devices:
        d.start()
    try:
        code = _record(tmp_path, devices, duration=4.0)
    finally:
        for d in devices:
            d.stop()
    assert code == 1
    path = bids.motion_path(tmp_path, "01", "reaching", "imu")
    rec = bids.read_motion(path)  # valid up to the last good sample
    assert 0.8 * FS < rec.n_samples < 2.5 * FS
    meta = json.loads(path.with_name(path.name.replace("_motion.tsv", "_motion.json")).read_text())
    assert meta["RecordingStatus"].startswith("stopped: forearm")


@pytest.mark.slow  # real-time streaming over pseudo-terminals
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_line_protocol_units(tmp_path, signals, transport):
    device = VirtualLineIMU(*signals["forearm"], FS, seed=5, transport=transport)
    device.start()
    try:
        assert _record(tmp_path, [device], protocol="lines", duration=1.5,
                       extra=["--points", "forearm", "--units", "acc=g,gyr=deg/s,mag=uT,t=ms"]) == 0
    finally:
        device.stop()
    rec = bids.read_motion(bids.motion_path(tmp_path, "01", "reaching", "imu"))
    acc = rec.points["forearm"].acc
    # still start: the accelerometer reads ~9.81 m/s^2 again after g -> m/s^2
    norms = np.linalg.norm(acc[:50], axis=1)
    npt.assert_allclose(norms.mean(), 9.81, rtol=0, atol=0.1)
    npt.assert_allclose(norms, 9.81, rtol=1e-05, atol=0.4)
    assert np.isfinite(acc).all()


@pytest.mark.slow  # real-time streaming over pseudo-terminals
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_xbus_commands_and_errors(signals, transport):
    device = VirtualMTi(*signals["upper_arm"], FS, device_id=0x0123ABCD, transport=transport)
    device.start()
    try:
        port = serial.serial_for_url(device.port, timeout=0.05)
        mti = XbusDevice(port)
        mti.go_to_config()
        assert mti.device_id() == 0x0123ABCD
        echoed = mti.set_output_configuration(100)
        assert (0x4020, 100) in echoed and (0x1020, 0xFFFF) in echoed
        mti.go_to_measurement()
        with pytest.raises(xbus.XbusError, match="refused"):
            mti.set_output_configuration(50)  # not allowed while measuring
        port.close()
    finally:
        device.stop()


def test_a_virtual_device_takes_the_transport_its_platform_has():
    """Pseudo-terminals where the platform has them (Linux, macOS: a device path), a
    loopback socket elsewhere (Windows: a ``socket://`` URL); an unknown transport is
    refused."""
    import os

    expected = "pty" if hasattr(os, "openpty") and os.name == "posix" else "socket"
    assert default_transport() == expected
    zeros = np.zeros((10, 3))
    device = VirtualMTi(zeros, zeros, zeros, FS)
    try:
        assert device.port.startswith("/dev/") == (expected == "pty")
    finally:
        device.stop()
    sock = VirtualMTi(zeros, zeros, zeros, FS, transport="socket")
    try:
        assert sock.port.startswith("socket://127.0.0.1:")
    finally:
        sock.stop()
    with pytest.raises(ValueError, match="unknown transport"):
        VirtualMTi(zeros, zeros, zeros, FS, transport="usb")


def test_line_format_parsing():
    fmt = LineFormat.parse("n,ax,ay,az", units="acc=g")
    assert fmt.units["acc"] == "g"
    with pytest.raises(ArmtrackError, match="unknown unit"):
        LineFormat.parse("ax,ay,az", units="acc=furlong")


@pytest.mark.parametrize("acc, genuine", [
    ([0.0, 0.0, 9.81], True),
    ([1e30, 0.0, 9.81], False),       # no accelerometer measures that
    ([float("nan"), 0.0, 9.81], False),
])
def test_implausible_frames_are_refused(acc, genuine):
    import struct

    from armtrack.io.xbus_measuring import MeasuringCheck

    payload = (struct.pack(">HBH", 0x1020, 2, 1) + struct.pack(">HBI", 0x1060, 4, 100)
               + struct.pack(">HB3f", 0x4020, 12, *acc))
    message = xbus.XbusParser().feed(xbus.encode(0x36, payload))[0]
    ok, items = MeasuringCheck().check(message)
    assert ok == genuine and (items is not None) == genuine


def test_status_line_shows_rate_drops_and_errors_per_device(tmp_path):
    from armtrack.acquire.recorder import _show_status

    class Bar:
        def set_postfix(self, values, refresh):
            self.values = values

    recorder = Recorder(tmp_path, "01", "reaching", FS, ["upper_arm", "forearm"])
    recorder.stats["upper_arm"].samples = 200
    recorder.stats["forearm"].samples = 150
    recorder.stats["forearm"].rows_missing, recorder.stats["forearm"].checksum_errors = 3, 7
    bar = Bar()
    import time

    shown = _show_status(bar, recorder, ({"upper_arm": 100, "forearm": 100},
                                          time.monotonic() - 1.0))
    rate = float(bar.values["upper_arm"].split("/s")[0])
    assert 90 <= rate <= 100  # 100 samples in a little over 1 s
    assert bar.values["forearm"].endswith("miss 3 crc 7")
    assert shown[0] == {"upper_arm": 200, "forearm": 150}


def test_a_first_recording_describes_its_dataset_and_keeps_a_studys_own(tmp_path):
    import json

    rec = Recorder(tmp_path / "new", "01", "reaching", FS, ["upper_arm", "forearm"])
    rec.open()
    rec.close()
    description = json.loads((tmp_path / "new" / "dataset_description.json").read_text())
    assert description["Name"] == "new" and description["BIDSVersion"] == "1.9.0"
    assert description["GeneratedBy"][0]["Name"] == "armtrack acquire"
    own = tmp_path / "study" / "dataset_description.json"
    own.parent.mkdir()
    own.write_text('{"Name": "our study", "BIDSVersion": "1.9.0"}\n')
    rec = Recorder(tmp_path / "study", "01", "reaching", FS, ["upper_arm", "forearm"])
    rec.open()
    rec.close()
    assert own.read_text() == '{"Name": "our study", "BIDSVersion": "1.9.0"}\n'


def test_a_conflicting_length_is_refused_before_any_port_is_opened(tmp_path, capsys):
    from armtrack.io import bids as bids_io

    bids_io.record_participant(tmp_path, "01", upper_arm_length=0.30, forearm_length=0.26)
    before = (tmp_path / "participants.tsv").read_bytes()
    assert main(["acquire", "--port", str(tmp_path / "no-such-port"), "--port",
                 str(tmp_path / "nor-this"), "--subject", "01", "--task", "reaching",
                 "--out", str(tmp_path), "--upper-arm-length", "0.34", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "sub-01's upper_arm_length is 0.3 m already; not changed to 0.34 m" in err
    assert (tmp_path / "participants.tsv").read_bytes() == before
    assert not list(tmp_path.rglob("*_motion.tsv"))
