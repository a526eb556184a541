"""Virtual serial IMUs on pseudo-terminals, for tests and demos without hardware.

``VirtualMTi`` speaks Xbus: it answers GoToConfig, ReqDID, SetOutputConfiguration and
GoToMeasurement, then streams MTData2 packets from given signals with the item layout of a
real MTi-G-710 (the captures in ``shared/data/xbus``: PacketCounter, SampleTimeFine,
UTCTime, StatusWord, EulerAngles, Acceleration, DeltaV, RateOfTurn, DeltaQ, MagneticField,
and GNSS items: LatLon, AltitudeEllipsoid, VelocityXYZ every packet, a 94-byte PVT record at
4 Hz) in any of the four number formats; ``layout="minimal"`` sends only what a recording
asks for.  Its increments relate to its rates as the captured device's do: DeltaQ is the
rate of turn's integral to the rounding, DeltaV the acceleration's to a little noise
(:data:`DELTA_V_SPREAD`).  ``VirtualLineIMU`` prints CSV lines.  Both
sit on the master side of an ``os.openpty()`` pair where the platform has pseudo-terminals
(Linux, macOS), and pyserial opens ``.port`` (the slave) exactly as it opens hardware; on
Windows, which has none, on a TCP socket of the loopback, and ``.port`` is its
``socket://127.0.0.1:PORT`` URL, which pyserial opens as a port too
(``serial.serial_for_url``, as the recorder opens every port).  A fault mode corrupts
bytes, drops packets, stalls and disconnects.  Everything sent is kept in ``sent`` for
comparison.
"""

from __future__ import annotations

import datetime
import os
import select
import socket
import threading
import time
from dataclasses import dataclass

import numpy as np

from armtrack.io import xbus
from armtrack.io.units import STANDARD_GRAVITY

#: how a virtual device meets its host: a pseudo-terminal, or a TCP socket of the loopback
TRANSPORTS = ("pty", "socket")


def default_transport() -> str:
    """``pty`` where the platform has pseudo-terminals (Linux, macOS), else ``socket``
    (Windows)."""
    try:
        import termios  # noqa: F401  (POSIX only; tty needs it)
    except ImportError:
        return "socket"
    return "pty" if hasattr(os, "openpty") else "socket"


class _PseudoTerminal:
    """The device's side of a pseudo-terminal pair; ``port`` is the other side's path,
    which pyserial opens as it opens hardware."""

    def __init__(self):
        import tty  # POSIX only

        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.port = os.ttyname(self.slave)

    def send(self, data: memoryview) -> int | None:
        """Bytes of ``data`` the port took (None: none now, it is full)."""
        try:
            return os.write(self.master, data)
        except BlockingIOError:
            return None

    def received(self) -> bytes:
        """What the host sent since the last call (b"" if nothing)."""
        ready, _, _ = select.select([self.master], [], [], 0)
        if not ready:
            return b""
        try:
            return os.read(self.master, 4096)
        except OSError:
            return b""

    def close(self) -> None:
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


class _LoopbackSocket:
    """A listening TCP socket of the loopback; ``port`` is its ``socket://`` URL, which
    pyserial opens as a port (``serial.serial_for_url``).  Until the host connects, the
    device waits to send, as it would on a pseudo-terminal nobody reads."""

    def __init__(self):
        self.server = socket.create_server(("127.0.0.1", 0))
        self.server.setblocking(False)
        self.port = f"socket://127.0.0.1:{self.server.getsockname()[1]}"
        self.client: socket.socket | None = None

    def _connection(self) -> socket.socket | None:
        if self.client is None:
            try:
                self.client, _ = self.server.accept()
            except OSError:  # nobody connected yet (BlockingIOError), or closed
                return None
            self.client.setblocking(False)
            self.client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        return self.client

    def send(self, data: memoryview) -> int | None:
        """Bytes of ``data`` the host's socket took (None: none now, or nobody connected:
        a host that closed the port leaves the device waiting for the next)."""
        connection = self._connection()
        if connection is None:
            return None
        try:
            return connection.send(data)
        except BlockingIOError:
            return None
        except OSError:  # the host closed the port
            self._hang_up()
            return None

    def received(self) -> bytes:
        """What the host sent since the last call (b"" if nothing)."""
        connection = self._connection()
        if connection is None:
            return b""
        try:
            data = connection.recv(4096)
        except BlockingIOError:
            return b""
        except OSError:
            data = b""
        if not data:  # the host closed the port
            self._hang_up()
        return data

    def _hang_up(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None

    def close(self) -> None:
        for sock in (self.client, self.server):
            if sock is not None:
                try:
                    sock.close()
                except OSError:
                    pass


@dataclass
class Faults:
    """Misbehaviour of a virtual device.

    Attributes
    ----------
    corrupt : float
        Probability that a byte is flipped.
    drop : float
        Probability that a packet is not sent at all.
    stall_at, stall_for : float or None
        Stop sending for ``stall_for`` s once ``stall_at`` s of samples were sent.
    disconnect_at : float or None
        Close the port (as if unplugged) after this many seconds of samples.
    """

    corrupt: float = 0.0
    drop: float = 0.0
    stall_at: float | None = None
    stall_for: float = 0.0
    disconnect_at: float | None = None


class _VirtualDevice(threading.Thread):
    def __init__(self, acc, gyr, mag, fs: float, *, speed: float = 1.0,
                 faults: Faults | None = None, seed: int = 0, name: str = "virtual",
                 transport: str | None = None):
        super().__init__(name=f"armtrack-{name}", daemon=True)
        self.acc, self.gyr, self.mag = (np.asarray(a, dtype=float) for a in (acc, gyr, mag))
        self.fs, self.speed = fs, speed
        self.faults = faults or Faults()
        self.rng = np.random.default_rng(seed)
        transport = transport or default_transport()
        if transport not in TRANSPORTS:
            raise ValueError(f"unknown transport {transport!r} (known: {', '.join(TRANSPORTS)})")
        self.endpoint = _PseudoTerminal() if transport == "pty" else _LoopbackSocket()
        self.port = self.endpoint.port
        self.sent: list[dict] = []  # per sample: index, dropped, corrupted
        self._halt = threading.Event()
        self.streaming = threading.Event()
        self.disconnected = False
        self.started_at: float | None = None  # host time of the first sample

    def stop(self) -> None:
        self._halt.set()
        if self.is_alive():
            self.join(timeout=2)
        self._close()

    def _close(self):
        self.endpoint.close()

    def _corrupt(self, data: bytes) -> tuple[bytes, bool]:
        """The fault mode's byte corruption; also whether any byte was altered."""
        if not self.faults.corrupt:
            return data, False
        flips = self.rng.random(len(data)) < self.faults.corrupt
        if not flips.any():
            return data, False
        buf = bytearray(data)
        for i in np.flatnonzero(flips):
            buf[i] ^= int(self.rng.integers(1, 256))
        return bytes(buf), True

    def _emit(self, index: int) -> bytes | None:
        """Sample ``index`` as it leaves the device under the fault mode (None: dropped),
        recorded in ``sent``."""
        dropped = bool(self.faults.drop and self.rng.random() < self.faults.drop)
        frame, corrupted = (None, False) if dropped else self._corrupt(self._encode(index))
        self.sent.append({"index": index, "dropped": dropped, "corrupted": corrupted})
        return frame

    def stream_bytes(self, count: int | None = None) -> bytes:
        """What the device would send for its first ``count`` samples, faults included
        (corruption and drops; no timing), without a port; recorded in ``sent``."""
        frames = (self._emit(index) for index in range(len(self.acc) if count is None
                                                        else count))
        return b"".join(frame for frame in frames if frame is not None)

    def _write(self, data: bytes) -> None:
        """Send bytes as they are (waiting until the port takes them, or a stop)."""
        view = memoryview(data)
        while view and not self._halt.is_set():
            written = self.endpoint.send(view)
            if written is None:
                time.sleep(0.001)
                continue
            view = view[written:]

    def _encode(self, index: int) -> bytes:
        raise NotImplementedError

    def _commands(self) -> None:
        """Read and answer what the host sent (Xbus only)."""

    def run(self) -> None:
        start, index = None, 0
        stalled = False
        while not self._halt.is_set() and index < len(self.acc):
            self._commands()
            if not self.streaming.is_set():
                time.sleep(0.002)
                continue
            if start is None:
                start = time.monotonic()
                self.started_at = start
            elapsed = index / self.fs
            f = self.faults
            if f.disconnect_at is not None and elapsed >= f.disconnect_at:
                self.disconnected = True
                self._close()
                return
            if f.stall_at is not None and elapsed >= f.stall_at and not stalled:
                stalled = True
                time.sleep(f.stall_for / self.speed)
                start += f.stall_for / self.speed
            due = start + elapsed / self.speed
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            frame = self._emit(index)
            if frame is not None:
                self._write(frame)
            index += 1


#: S.D. per axis (m/s^2) of the difference between an MTi's Acceleration and its DeltaV over
#: the period: measured on the captured MTi-G-710 (../shared/data/xbus capture 1, at rest;
#: its rate of turn and DeltaQ, in contrast, agree to the rounding), where the output filter
#: and the increments' integral see different parts of the sensor's noise
DELTA_V_SPREAD = np.array([1.3e-4, 3.0e-5, 1.8e-4])


#: the UTC of fine time 0 on the virtual devices
UTC_EPOCH = datetime.datetime(2026, 12, 13, 10, 0, 0)


def _utc_time(ticks: int) -> dict:
    """UTCTime as a real MTi-G-710 stamps a sample: its fine time (10 kHz ticks, unwrapped)
    plus the device's offset to UTC, exactly (../shared/data/xbus captures 1 and 5); flags
    0x37, date and time valid, as the captures'."""
    stamp = UTC_EPOCH + datetime.timedelta(seconds=ticks // xbus.FINE_TICKS_PER_S,
                                           microseconds=ticks % xbus.FINE_TICKS_PER_S
                                           * (1_000_000 // xbus.FINE_TICKS_PER_S))
    return {"ns": stamp.microsecond * 1000, "year": stamp.year, "month": stamp.month,
            "day": stamp.day, "hour": stamp.hour, "minute": stamp.minute,
            "second": stamp.second, "flags": 0x37}


class VirtualMTi(_VirtualDevice):
    """A simulated Xsens MTi on a pseudo-terminal or a loopback socket (see the module
    docstring).

    Parameters
    ----------
    acc, gyr, mag : ndarray (N, 3)
        m/s^2, rad/s, field (any unit) to stream.
    fs : float
        Output rate, Hz (SetOutputConfiguration may set another; this one is used).
    speed : float
        Real-time factor (2 streams twice as fast); device time stays ``k / fs``.
    device_id : int
        Answer to ReqDID.
    counter_start : int
        First PacketCounter (16 bit, wraps).
    time_offset : float
        Device time of the first sample, s (SampleTimeFine = 10 kHz ticks, wraps at 2^32).
    layout : {"mti-g-710", "minimal"}
        The captured device's items, or PacketCounter, SampleTimeFine, Acceleration,
        RateOfTurn, MagneticField only.
    number_format : int
        0 Float32 (the captures'), 1 FP12.20, 2 FP16.32, 3 Float64.
    transport : {"pty", "socket"}, optional
        How the host reaches it: a pseudo-terminal (``.port`` its path; the default where
        the platform has them) or a TCP socket of the loopback (``.port`` a ``socket://``
        URL; the default on Windows).
    """

    def __init__(self, acc, gyr, mag, fs, *, device_id: int = 0x00B421E6,
                 counter_start: int = 0, time_offset: float = 0.0, layout: str = "mti-g-710",
                 number_format: int = 0, **kwargs):
        super().__init__(acc, gyr, mag, fs, **kwargs)
        if layout not in ("mti-g-710", "minimal"):
            raise ValueError(f"unknown layout {layout!r}")
        self.device_id = device_id
        self.counter_start = counter_start
        self.time_offset = time_offset
        self.layout, self.number_format = layout, number_format
        self.parser = xbus.XbusParser()
        self.output_configuration: list = []
        # what the device's own filter would report: the rates integrated from rest
        from armtrack.core.rotations import quat_cumulative_product, quat_from_rotvec

        self._delta_q = quat_from_rotvec(self.gyr / fs)
        self._orientation = quat_cumulative_product(self._delta_q)
        # DeltaV as a real MTi's: the specific force's integral, off its Acceleration by a
        # little noise (DELTA_V_SPREAD); a generator of its own, so that the faults drawn
        # from the device's seed do not depend on it
        spread = np.random.default_rng([kwargs.get("seed", 0), 0x4010]).standard_normal(
            np.shape(self.acc)) * DELTA_V_SPREAD
        self.acc_increments = (self.acc + spread) / fs

    #: item ids of each layout before number format: the captured MTi-G-710's, and what
    #: a recording configures (:data:`armtrack.acquire.devices.RECORDING_OUTPUTS`)
    LAYOUTS = {"mti-g-710": (0x1020, 0x1060, 0x1010, 0xE020, 0x2030, 0x4020, 0x4010, 0x8020,
                             0x8030, 0xC020, 0x5040, 0x5020, 0xD010, 0x7010),
               "minimal": (0x1020, 0x1060, 0x4020, 0x8020, 0xC020, 0x4010, 0x8030)}

    def layout_ids(self) -> list[int]:
        """Data ids sent: those of SetOutputConfiguration once configured (as a real device
        does), the layout's otherwise (numbers in ``number_format``)."""
        if self.output_configuration:
            return [data_id for data_id, _ in self.output_configuration
                    if data_id & 0xFFF0 in self.LAYOUTS["mti-g-710"]]
        numbers = {q for q, spec in xbus.ITEMS.items() if spec.kind == "numbers"}
        return [q | self.number_format if q in numbers else q for q in self.LAYOUTS[self.layout]]

    def values(self, index: int) -> list[tuple[int, object]]:
        """The MTData2 items of sample ``index`` as ``(data_id, value)`` pairs."""
        from armtrack.core.rotations import to_rotation

        seconds = self.time_offset + index / self.fs
        ticks = int(round(seconds * xbus.FINE_TICKS_PER_S))
        available = {
            0x1020: lambda: (self.counter_start + index) & 0xFFFF,
            0x1060: lambda: ticks & 0xFFFFFFFF,
            0x1010: lambda: _utc_time(ticks),
            0xE020: lambda: 0x00000005,
            0x2030: lambda: np.rad2deg(to_rotation(self._orientation[index]).as_euler("xyz")),
            0x4020: lambda: self.acc[index], 0x4010: lambda: self.acc_increments[index],
            0x8020: lambda: self.gyr[index], 0x8030: lambda: self._delta_q[index],
            0xC020: lambda: self.mag[index], 0x5040: lambda: [57.679447, 11.882570],
            0x5020: lambda: [81.78], 0xD010: lambda: [0.0, 0.0, 0.0],
            0x7010: lambda: bytes(94),
        }
        pvt_every = max(1, int(round(self.fs / 4)))  # the GNSS receiver's 4 Hz PVT record
        return [(data_id, available[data_id & 0xFFF0]()) for data_id in self.layout_ids()
                if data_id & 0xFFF0 != 0x7010 or index % pvt_every == 0]

    def _encode(self, index: int) -> bytes:
        return xbus.encode(xbus.MID["MTData2"], xbus.encode_mtdata2(self.values(index)))

    def _commands(self) -> None:
        data = self.endpoint.received()
        if not data:
            return
        for message in self.parser.feed(data):
            mid = message.mid
            if mid == xbus.MID["GoToConfig"]:
                self.streaming.clear()
                self._write(xbus.encode(mid + 1))
            elif mid == xbus.MID["ReqDID"]:
                self._write(xbus.encode(xbus.MID["DeviceID"],
                                                  self.device_id.to_bytes(4, "big")))
            elif mid == xbus.MID["SetOutputConfiguration"]:
                if self.streaming.is_set():  # only in config mode, as the real device
                    self._write(xbus.encode(xbus.MID["Error"], b"\x04"))
                    continue
                self.output_configuration = xbus.parse_output_configuration(message.payload)
                self._write(xbus.encode(mid + 1, message.payload))
            elif mid == xbus.MID["GoToMeasurement"]:
                self._write(xbus.encode(mid + 1))
                self.streaming.set()
            else:
                self._write(xbus.encode(xbus.MID["Error"], b"\x04"))


class VirtualLineIMU(_VirtualDevice):
    """A microcontroller IMU printing ``t_ms,ax,ay,az,gx,gy,gz,mx,my,mz`` lines (acc in g,
    rates in deg/s, field in uT), streaming as soon as it exists."""

    def __init__(self, acc, gyr, mag, fs, **kwargs):
        super().__init__(acc, gyr, mag, fs, **kwargs)
        self.streaming.set()

    def _encode(self, index: int) -> bytes:
        values = np.concatenate([[1000.0 * index / self.fs], self.acc[index] / STANDARD_GRAVITY,
                                 np.rad2deg(self.gyr[index]), self.mag[index]])
        return (",".join(f"{v:.6f}" for v in values) + "\n").encode()


@dataclass
class Comparison:
    """What a recording kept of what a virtual device sent.

    Attributes
    ----------
    shifts : set of int
        ``sent index - row`` over the rows found; one value means one consistent clock.
    found : set of int
        Sent samples present in the recording.
    missing_good : list of int
        Samples sent intact (neither dropped nor corrupted) yet absent, within the
        recorded span.
    foreign : int
        Rows holding values never sent: corrupted frames that the 8-bit checksum let
        through (about 1 in 256 of them) with their item structure intact.
    """

    shifts: set
    found: set
    missing_good: list
    foreign: int


def compare_sent(device: _VirtualDevice, written_acc: np.ndarray) -> Comparison:
    """Match recorded accelerometer rows (N, 3) to the samples a virtual device sent.

    Quantised sensors repeat values now and then; a row whose values were sent more than
    once is matched to the occurrence that fits the shift of the unambiguous rows.
    """
    from collections import Counter

    sent = device.acc.astype(np.float32)
    lookup: dict[tuple, list] = {}
    for k in range(len(sent)):
        lookup.setdefault(tuple(sent[k].tolist()), []).append(k)  # -0.0 == 0.0
    candidates, foreign = [], 0
    for row, values in enumerate(written_acc):
        if np.all(np.isfinite(values)):
            ks = lookup.get(tuple(values.astype(np.float32).tolist()))
            if ks is None:
                foreign += 1
            else:
                candidates.append((row, ks))
    unique = Counter(ks[0] - row for row, ks in candidates if len(ks) == 1)
    usual = unique.most_common(1)[0][0] if unique else 0
    shifts, found = set(), set()
    for row, ks in candidates:
        k = min(ks, key=lambda k: abs(k - row - usual))
        shifts.add(k - row)
        found.add(k)
    good = [e["index"] for e in device.sent if not (e["dropped"] or e["corrupted"])]
    if found:
        first, last = min(found), max(found)
        missing = [k for k in good if first <= k <= last and k not in found]
    else:
        missing = good
    return Comparison(shifts, found, missing, foreign)
