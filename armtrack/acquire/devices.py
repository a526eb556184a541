"""Serial IMU devices: Xsens MTi/MTw over Xbus, and microcontroller IMUs printing lines.

A device reader turns a byte stream into :class:`Sample` objects.  Readers never block the
caller: :class:`DeviceThread` runs one per port, writes every received byte to an append-only
raw log *before* parsing, and queues samples for the recorder.
"""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from armtrack.core.errors import ArmtrackError
from armtrack.io import xbus
from armtrack.io.units import STANDARD_GRAVITY
from armtrack.io.xbus_measuring import FINE_TICKS_PER_S, MeasuringCheck, is_event

DEG = np.pi / 180.0


@dataclass
class Sample:
    """One IMU sample as received.

    Attributes
    ----------
    host_time : float
        ``time.monotonic()`` when its bytes arrived, s.
    device_time : float or None
        Device clock, s (Xbus SampleTimeFine / 1e4, or a line's time column).
    counter : int or None
        Device packet counter (16 bit for Xbus).
    acc, gyr, mag : ndarray (3,) or None
        m/s^2, rad/s, and the field in the device's unit.
    delta_q : ndarray (4,) or None
        The device's orientation increment over the sample period (Xsens DeltaQ, w x y z).
    delta_v : ndarray (3,) or None
        The device's velocity increment over the sample period, m/s (Xsens DeltaV).
    """

    host_time: float
    device_time: float | None
    counter: int | None
    acc: np.ndarray | None
    gyr: np.ndarray | None
    mag: np.ndarray | None
    delta_q: np.ndarray | None = None
    delta_v: np.ndarray | None = None


# ----------------------------------------------------------------------------------- Xbus

#: MTData2 items a recording asks for: counter, fine sample time, acc, rate of turn, field,
#: and the device's own increments over each period (DeltaV, DeltaQ: what orientation
#: estimation is fed by default, reports/benchmarks.md "Device increments")
RECORDING_OUTPUTS = (0x1020, 0x1060, 0x4020, 0x8020, 0xC020, 0x4010, 0x8030)


def xbus_sample(items: xbus.MTData2, host_time: float) -> Sample:
    """A :class:`Sample` from the decoded items of an MTData2 message."""
    fine = items.get("SampleTimeFine")
    return Sample(host_time, None if fine is None else fine / FINE_TICKS_PER_S,
                  items.get("PacketCounter"), items.get("Acceleration"),
                  items.get("RateOfTurn"), items.get("MagneticField"),
                  items.get("DeltaQ"), items.get("DeltaV"))


class XbusDevice:
    """Configuration of an Xsens device over an open serial port (pyserial-like object).

    Every command waits for its acknowledgement (MID + 1); an Error message (0x42) or
    silence raises :class:`~armtrack.io.xbus.XbusError`.  Data messages that arrive meanwhile
    are kept in ``pending`` (nothing is lost while configuring).
    """

    def __init__(self, port, timeout: float = 1.0):
        self.port = port
        self.timeout = timeout
        self.parser = xbus.XbusParser()
        self.pending: list[xbus.Message] = []

    def command(self, mid: int, payload: bytes = b"") -> xbus.Message:
        self.port.write(xbus.encode(mid, payload))
        deadline = time.monotonic() + self.timeout
        while time.monotonic() < deadline:
            data = self.port.read(max(1, getattr(self.port, "in_waiting", 0) or 1))
            for message in self.parser.feed(data):
                if message.mid == mid + 1:
                    return message
                if message.mid == xbus.MID["Error"]:
                    code = message.payload[0] if message.payload else None
                    raise xbus.XbusError(f"device refused message 0x{mid:02X} "
                                         f"(error code {code})", code)
                self.pending.append(message)
        raise xbus.XbusError(f"no acknowledgement of message 0x{mid:02X} within "
                             f"{self.timeout:g} s")

    def go_to_config(self) -> None:
        self.command(xbus.MID["GoToConfig"])

    def device_id(self) -> int:
        reply = self.command(xbus.MID["ReqDID"])
        return int.from_bytes(reply.payload[:4], "big")

    def set_output_configuration(self, rate: int, outputs=RECORDING_OUTPUTS) -> list:
        """Ask for ``outputs`` at ``rate`` Hz (counter and sample time at every sample)."""
        items = [(data_id, 0xFFFF if data_id in (0x1020, 0x1060) else int(rate))
                 for data_id in outputs]
        reply = self.command(xbus.MID["SetOutputConfiguration"], xbus.output_configuration(items))
        return xbus.parse_output_configuration(reply.payload)

    def go_to_measurement(self) -> None:
        self.command(xbus.MID["GoToMeasurement"])


def genuine(message: xbus.Message, bus_id: int = xbus.MASTER) -> bool:
    """Whether a checksum-valid frame, judged alone, can come from a measuring device on
    ``bus_id`` (see :mod:`armtrack.io.xbus_measuring`; continuity needs a stream)."""
    return MeasuringCheck(bus_id).check(message)[0]


def fine_time(sample: Sample) -> int | None:
    """A sample's SampleTimeFine, 10-kHz ticks as the device sent them (None without
    one)."""
    return None if sample.device_time is None else round(sample.device_time * FINE_TICKS_PER_S)


class XbusStream:
    """Bytes to samples for a measuring Xbus device.

    Frames are judged by :class:`~armtrack.io.xbus_measuring.MeasuringCheck`; a refused
    frame counts as a checksum error and the parser looks for genuine frames inside it.  A
    doubtful frame's sample (:meth:`~armtrack.io.xbus_consistency.ValueConsistency.
    doubtful_fine`), and those after it, wait for the frame that decides it: one packet
    later, or the end of the stream (:meth:`flush`), where it is kept.

    Parameters
    ----------
    bus_id : int
        Bus id of the device's frames: 0xFF (master) for a device on its own port, 1 to
        32 behind an Xbus Master.
    rate : float, optional
        Packet rate, Hz (learnt from the stream when not given).
    """

    def __init__(self, bus_id: int = xbus.MASTER, rate: float | None = None):
        self.bus_id = bus_id
        self.check = MeasuringCheck(bus_id, rate)
        self.parser = xbus.XbusParser(validate=self._accept,
                                      unjudged=lambda: self.check.unjudged)
        self._host_time = 0.0
        self._samples: list[Sample] = []

    def _accept(self, message: xbus.Message) -> bool:
        # the check that accepts a frame also yields its items: each frame decoded once
        ok, items = self.check.check(message)
        if ok and items is not None and not is_event(items):  # GNSS records: no sample
            self._samples.append(xbus_sample(items, self._host_time))
        return ok

    def _take(self) -> list[Sample]:
        if self.check.learning:
            return []  # held back until the packet rate is known and they can be judged
        untrusted = self.check.take_learnt()
        refuted = self.check.values.take_refuted()
        out = [s for s in self._samples
               if (s.counter, fine_time(s)) not in untrusted and fine_time(s) not in refuted] \
            if untrusted or refuted else self._samples
        # a doubtful sample (and those after it, in order) waits for the frame after it
        doubtful = self.check.values.doubtful_fine
        at = next((k for k, s in enumerate(out) if fine_time(s) == doubtful), len(out)) \
            if doubtful is not None else len(out)
        out, self._samples = out[:at], out[at:]
        return out

    def feed(self, data: bytes, host_time: float) -> list[Sample]:
        """Samples completed by ``data`` (arrived at ``host_time``, monotonic s)."""
        self._host_time = host_time
        self.parser.feed(data)
        return self._take()

    def flush(self, host_time: float) -> list[Sample]:
        """At the end of a stream: samples held back behind a false frame start (or while
        the packet rate was being learnt)."""
        self._host_time = host_time
        self.parser.flush()
        self.check.finish_learning()
        self.check.values.release_doubt()  # no frame comes to decide
        return self._take()

    @property
    def errors(self) -> int:
        """Frames refused: bad checksum, or not a frame the device can have sent."""
        return self.parser.checksum_errors


# --------------------------------------------------------------------------------- lines

_LINE_UNITS = {"m/s^2": 1.0, "g": STANDARD_GRAVITY, "rad/s": 1.0, "deg/s": DEG, "uT": 1.0,
               "mT": 1e3, "gauss": 100.0, "a.u.": 1.0, "s": 1.0, "ms": 1e-3, "us": 1e-6}


@dataclass
class LineFormat:
    """How a microcontroller prints a sample: one line, delimited values.

    Attributes
    ----------
    columns : list of str
        Names per value: ``t`` (device time), ``ax ay az``, ``gx gy gz``, ``mx my mz``,
        ``n`` (counter); anything else is ignored.
    delimiter : str or None
        ``","``, ``"\\t"``..., None for any whitespace.
    units : dict
        ``acc``, ``gyr``, ``mag``, ``t`` units (see ``_LINE_UNITS``).
    """

    columns: list = field(default_factory=lambda: ["t", "ax", "ay", "az", "gx", "gy", "gz",
                                                   "mx", "my", "mz"])
    delimiter: str | None = ","
    units: dict = field(default_factory=lambda: {"acc": "m/s^2", "gyr": "rad/s", "mag": "uT",
                                                 "t": "ms"})

    @classmethod
    def parse(cls, columns: str, delimiter: str | None = ",", units: str | None = None):
        """From CLI strings: ``"t,ax,ay,..."`` and ``"acc=g,gyr=deg/s,t=ms"``."""
        fmt = cls(columns=[c.strip() for c in columns.split(",")], delimiter=delimiter)
        if units:
            for item in units.split(","):
                key, _, value = item.partition("=")
                if value.strip() not in _LINE_UNITS:
                    raise ArmtrackError(None, f"unknown unit {value!r} for {key}")
                fmt.units[key.strip()] = value.strip()
        return fmt


class LineStream:
    """Bytes to samples for a line-protocol IMU; malformed lines are counted, not fatal."""

    def __init__(self, fmt: LineFormat):
        self.fmt = fmt
        self._partial = b""
        self.errors = 0
        idx = {name: i for i, name in enumerate(fmt.columns)}
        self._idx = idx
        self._scale = {k: _LINE_UNITS[v] for k, v in fmt.units.items()}

    def _triple(self, values, names, scale):
        if all(n in self._idx for n in names):
            return np.array([values[self._idx[n]] for n in names]) * scale
        return None

    def feed(self, data: bytes, host_time: float) -> list[Sample]:
        lines = (self._partial + data).split(b"\n")
        self._partial = lines.pop()
        out = []
        for raw in lines:
            text = raw.decode("ascii", "replace").strip()
            if not text or text.startswith("#"):
                continue
            parts = text.split(self.fmt.delimiter) if self.fmt.delimiter else text.split()
            try:
                values = [float(p) for p in parts]
            except ValueError:
                self.errors += 1
                continue
            if len(values) != len(self.fmt.columns):
                self.errors += 1
                continue
            t = values[self._idx["t"]] * self._scale["t"] if "t" in self._idx else None
            n = int(values[self._idx["n"]]) if "n" in self._idx else None
            out.append(Sample(host_time, t, n,
                              self._triple(values, ("ax", "ay", "az"), self._scale["acc"]),
                              self._triple(values, ("gx", "gy", "gz"), self._scale["gyr"]),
                              self._triple(values, ("mx", "my", "mz"), self._scale["mag"])))
        return out

    def flush(self, host_time: float) -> list[Sample]:
        """At the end of a stream: an unterminated last line is not a sample."""
        if self._partial.strip():
            self.errors += 1
        self._partial = b""
        return []


# -------------------------------------------------------------------------------- threads

class DeviceThread(threading.Thread):
    """Reads one port: raw bytes to the log first, then samples to ``samples``.

    Stops on :meth:`stop`, on a read error (device unplugged: ``error`` says why) or at
    end of data.
    """

    def __init__(self, name: str, port, stream, raw_log, chunk: int = 4096):
        super().__init__(name=f"armtrack-{name}", daemon=True)
        self.point = name
        self.port = port
        self.stream = stream
        self.raw_log = raw_log
        self.chunk = chunk
        self.samples: queue.Queue = queue.Queue()
        self.bytes_read = 0
        self.error: str | None = None
        self._halt = threading.Event()
        self._last_flush = time.monotonic()

    def stop(self) -> None:
        self._halt.set()

    def run(self) -> None:
        try:
            while not self._halt.is_set():
                data = self.port.read(self.chunk)
                now = time.monotonic()
                if not data:
                    continue
                self.raw_log.write(data)
                self.bytes_read += len(data)
                if now - self._last_flush > 0.5:
                    self.raw_log.flush()
                    self._last_flush = now
                for sample in self.stream.feed(data, now):
                    self.samples.put(sample)
        except Exception as exc:  # serial.SerialException, OSError: device gone
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            self.raw_log.flush()
            # frames held back behind a false frame start are complete: keep them
            for sample in self.stream.flush(time.monotonic()):
                self.samples.put(sample)


def list_ports() -> list[tuple[str, str]]:
    """``(device, description)`` of the serial ports on this machine."""
    from serial.tools import list_ports as lp

    return [(p.device, p.description) for p in lp.comports()]
