"""The Xsens Xbus protocol: frames, a resynchronising stream parser, MTData2 and MTData.

Frame: preamble 0xFA, bus id (0xFF for the master device), message id, length (one byte;
0xFF announces a 2-byte big-endian extended length), payload, checksum; all bytes after the
preamble, checksum included, sum to 0 modulo 256.

MTData2 (MID 0x36) payloads are a sequence of items: a 2-byte data id, a 1-byte size and
the data (big-endian).  ``id & 0x0003`` is the number format (float32, FP12.20, FP16.32,
float64) and ``id & 0x000C`` the coordinate system (ENU, NED, NWU); ``id & 0xFFF0`` the
quantity.  Items are described once, in :data:`ITEMS` (every documented quantity); others
are skipped by their size.
"""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass, field

import numpy as np

PREAMBLE = 0xFA
MASTER = 0xFF
#: SampleTimeFine counts 10 kHz ticks in 32 bits
FINE_TICKS_PER_S, FINE_WRAP = 10_000, 1 << 32

MID = {
    "ReqDID": 0x00, "DeviceID": 0x01, "GoToMeasurement": 0x10, "GoToMeasurementAck": 0x11,
    "GoToConfig": 0x30, "GoToConfigAck": 0x31, "MTData": 0x32, "MTData2": 0x36, "WakeUp": 0x3E,
    "Error": 0x42, "SetOutputConfiguration": 0xC0, "SetOutputConfigurationAck": 0xC1,
    "ReqOutputConfiguration": 0xC0,
}

@dataclass(frozen=True)
class ItemSpec:
    """What an MTData2 item carries, by its quantity (``data_id & 0xFFF0``).

    Attributes
    ----------
    name : str
        The Xsens name (``Acceleration``, ``PacketCounter``, ...).
    kind : {"numbers", "integer", "utc", "bytes", "variable"}
        ``numbers``: ``count`` values in the id's number format (Float32, FP12.20,
        FP16.32, Float64); ``integer``: one big-endian integer of struct format ``fmt``;
        ``utc``: the 12-byte UTC time; ``bytes``: ``size`` bytes kept as they are;
        ``variable``: bytes of any length (lists of satellites).
    count : int
        Values of a ``numbers`` item.
    fmt : str
        Struct format of an ``integer`` item.
    size : int
        Bytes of a ``utc`` or ``bytes`` item.
    frame : bool
        The id carries a coordinate system (ENU, NED, NWU) in ``data_id & 0x000C``.
    """

    name: str
    kind: str
    count: int = 0
    fmt: str = ""
    size: int = 0
    frame: bool = False

    def fits(self, data_id: int, size: int) -> bool:
        """Whether ``size`` bytes are what this item is with the id's number format, and
        the id names a coordinate system the protocol has (ENU, NED, NWU; 0xC is none)."""
        if self.frame and data_id & 0x000C == 0x000C:
            return False
        if self.kind == "numbers":
            return size == self.count * VALUE_SIZE[data_id & 0x0003]
        if self.kind == "integer":
            return size == struct.calcsize(self.fmt)
        if self.kind in ("utc", "bytes"):
            return size == self.size
        return True


def _numbers(name, count, frame=False):
    return ItemSpec(name, "numbers", count=count, frame=frame)


def _integer(name, fmt):
    return ItemSpec(name, "integer", fmt=fmt)


#: every MTData2 quantity of the Xsens MT Low-Level Communication Protocol (MTi 1/10/100/
#: 600-series and MTi-G), by ``data_id & 0xFFF0``; items not listed here are skipped by
#: their size and do not make a frame suspect
ITEMS = {
    0x0810: _numbers("Temperature", 1),
    0x1010: ItemSpec("UTCTime", "utc", size=12),
    0x1020: _integer("PacketCounter", ">H"),
    0x1030: _integer("ITOW", ">I"),
    0x1040: _integer("GPSAge", ">B"),
    0x1050: _integer("PressureAge", ">B"),
    0x1060: _integer("SampleTimeFine", ">I"),
    0x1070: _integer("SampleTimeCoarse", ">I"),
    0x1080: ItemSpec("FrameRange", "bytes", size=4),
    0x2010: _numbers("Quaternion", 4, frame=True),
    0x2020: _numbers("RotationMatrix", 9, frame=True),
    0x2030: _numbers("EulerAngles", 3, frame=True),
    0x3010: _integer("BaroPressure", ">I"),
    0x4010: _numbers("DeltaV", 3),
    0x4020: _numbers("Acceleration", 3),
    0x4030: _numbers("FreeAcceleration", 3),
    0x4040: _numbers("AccelerationHR", 3),
    0x5010: _numbers("AltitudeMSL", 1),
    0x5020: _numbers("AltitudeEllipsoid", 1),
    0x5030: _numbers("PositionECEF", 3),
    0x5040: _numbers("LatLon", 2),
    0x7010: ItemSpec("GNSSPVTData", "bytes", size=94),
    0x7020: ItemSpec("GNSSSatInfo", "variable"),
    0x7030: ItemSpec("GNSSPVTPulse", "bytes", size=4),
    0x8020: _numbers("RateOfTurn", 3),
    0x8030: _numbers("DeltaQ", 4),
    0x8040: _numbers("RateOfTurnHR", 3),
    0x8830: ItemSpec("GPSDOP", "variable"),
    0x8840: ItemSpec("GPSSOL", "variable"),
    0x8880: ItemSpec("GPSTimeUTC", "variable"),
    0x88A0: ItemSpec("GPSSVInfo", "variable"),
    0xA010: ItemSpec("RawAccGyrMagTemp", "bytes", size=20),
    0xA020: ItemSpec("RawGyroTemp", "bytes", size=6),
    0xB010: ItemSpec("AnalogIn1", "bytes", size=2),
    0xB020: ItemSpec("AnalogIn2", "bytes", size=2),
    0xC020: _numbers("MagneticField", 3),
    0xD010: _numbers("VelocityXYZ", 3, frame=True),
    0xE010: _integer("StatusByte", ">B"),
    0xE020: _integer("StatusWord", ">I"),
    0xE080: _integer("DeviceID", ">I"),
    0xE090: _integer("LocationID", ">H"),
}
#: quantity of each item name
ITEM_IDS = {spec.name: quantity for quantity, spec in ITEMS.items()}
FORMATS = {0: "Float32", 1: "Fp1220", 2: "Fp1632", 3: "Float64"}
COORDINATES = {0x0: "EastNorthUp", 0x4: "NorthEastDown", 0x8: "NorthWestUp"}
#: bytes of one value per number format
VALUE_SIZE = {0: 4, 1: 4, 2: 6, 3: 8}


class XbusError(Exception):
    """A device answered with an Error message (MID 0x42), or did not answer."""

    def __init__(self, message: str, code: int | None = None):
        super().__init__(message)
        self.code = code


def valid_bus_id(bus_id: int) -> bool:
    """The master (0xFF) or a device on an Xbus Master (1 to 32)."""
    return bus_id == MASTER or 1 <= bus_id <= 32


def checksum(body: bytes) -> int:
    """Checksum byte for the bytes after the preamble (bus id, MID, length, payload)."""
    return (-sum(body)) & 0xFF


def encode(mid: int, payload: bytes = b"", bus_id: int = MASTER) -> bytes:
    """One Xbus frame (extended length for payloads of 255 bytes or more)."""
    n = len(payload)
    if n < 0xFF:
        body = bytes([bus_id, mid, n]) + payload
    elif n <= 0xFFFF:
        body = bytes([bus_id, mid, 0xFF, n >> 8, n & 0xFF]) + payload
    else:
        raise ValueError("Xbus payloads are at most 65535 bytes")
    return bytes([PREAMBLE]) + body + bytes([checksum(body)])


@dataclass
class Message:
    """A decoded frame: message id, payload, bus id, and the raw frame bytes."""

    mid: int
    payload: bytes
    bus_id: int = MASTER
    raw: bytes = b""


@dataclass
class XbusParser:
    """Streaming frame parser: feed bytes in any pieces, get complete, valid messages.

    After garbage or a bad checksum it resynchronises at the next preamble, so a valid
    frame is never lost because of what came before it; a false preamble announcing a
    long frame can hold later frames back until its bytes have arrived (or :meth:`flush`
    at the end of the stream).  ``validate`` may refuse frames that pass the checksum but
    cannot be genuine; they count as checksum errors.  Counters: ``frames``,
    ``checksum_errors``, ``skipped_bytes``.

    ``unjudged`` (optional callable() -> bool) says when ``validate`` has nothing to judge
    a frame by yet (a measuring stream's first frames: no counter and sample time taken to
    compare with).  A false frame that starts in garbage and passes the checksum would then
    be believed and swallow the genuine frame it runs into, so a frame is first confirmed
    by what follows it (:meth:`_overlapped`): it is refused if it is not followed by a
    frame start, and a frame that starts inside it passes the checksum and is.
    """

    max_length: int = 4096
    validate: object = None  # optional callable(Message) -> bool, a check beyond the checksum
    unjudged: object = None  # optional callable() -> bool: frames must be confirmed first
    frames: int = 0
    checksum_errors: int = 0
    skipped_bytes: int = 0
    _buffer: bytearray = field(default_factory=bytearray)
    _final: bool = False  # no more bytes will come (flush): what ends the buffer ends the data
    _taken: bytes | None = None  # the frame last taken, until what follows it is known

    def feed(self, data: bytes) -> list[Message]:
        """Add bytes; return the messages completed by them."""
        self._buffer += data
        out = []
        buf = self._buffer
        while True:
            if self._taken is not None and buf:
                recovered = self._swallowed(buf)
                if recovered is None:
                    break  # decided by bytes still to come
                if recovered:
                    out.append(recovered)
                    self.frames += 1
                    continue
            start = buf.find(PREAMBLE)
            if start < 0:
                self.skipped_bytes += len(buf)
                buf.clear()
                break
            if start:
                self.skipped_bytes += start
                del buf[:start]
            announced = self._announced(buf, 0)
            if announced is None:
                break
            if not announced:  # a stray 0xFA
                self.skipped_bytes += 1
                del buf[:1]
                continue
            header, length = announced
            total = header + length + 1
            if len(buf) < total:
                break
            frame = bytes(buf[:total])
            if sum(frame[1:]) & 0xFF:
                self.checksum_errors += 1
                self.skipped_bytes += 1
                del buf[:1]  # resynchronise on a later preamble (maybe inside this frame)
                continue
            if self.unjudged is not None and self.unjudged():
                overlapped = self._overlapped(buf, total)
                if overlapped is None:
                    break  # decided by bytes still to come
                if overlapped:
                    self.checksum_errors += 1
                    self.skipped_bytes += 1
                    del buf[:1]  # on to the frame inside it
                    continue
            message = Message(frame[2], frame[header:header + length], frame[1], frame)
            if self.validate is not None and not self.validate(message):
                # passed the 8-bit checksum by chance (1 in 256 corrupted frames): look for
                # the real frames it may have swallowed
                self.checksum_errors += 1
                self.skipped_bytes += 1
                del buf[:1]
                continue
            out.append(message)
            self.frames += 1
            del buf[:total]
            if self.validate is not None:
                self._taken = frame
        return out

    def _swallowed(self, buf: bytearray) -> Message | bool | None:
        """The genuine frame the frame last taken swallowed, if it was a false one: the
        taken frame is not followed by a frame start, and a frame starting inside it runs
        past its end, passes the checksum and ``validate`` (whose checks of the counter, the
        sample time and the values are what a frame on the device's grid must pass).  Such
        a frame is taken (its bytes after the last taken frame leave ``buf``) and returned;
        False where there is none (the last taken frame is then settled); None where the
        bytes that decide it have not all arrived.
        A false frame on the device's time grid that passed the checksum by chance would
        otherwise cost the genuine one it ran into (the false one's row is kept: it was
        taken before what follows it was known)."""
        taken = self._taken
        if buf[0] == PREAMBLE:
            self._taken = None
            return False
        start = taken.find(PREAMBLE, 1)
        while start > 0:
            joined = bytes(taken[start:]) + bytes(buf)
            length = self._frame_at(bytearray(joined), 0)
            if length is None:
                return None
            if length > len(taken) - start:  # it runs past the taken frame's end
                header = 6 if joined[3] == 0xFF else 4
                frame = joined[:length]
                message = Message(frame[2], frame[header:length - 1], frame[1], frame)
                if self.validate(message):
                    del buf[:length - (len(taken) - start)]
                    self._taken = frame
                    return message
            start = taken.find(PREAMBLE, start + 1)
        self._taken = None
        return False

    def _overlapped(self, buf: bytearray, total: int) -> bool | None:
        """Whether the checksum-valid frame of ``total`` bytes that starts ``buf`` gives way
        to a frame starting inside it: it is not followed by a frame start (nor by the end of
        the data), and a frame that starts inside it passes the checksum and is followed by
        one (or ends the data).  None: the bytes that decide it have not all arrived."""
        if len(buf) == total:
            return False if self._final else None
        if buf[total] == PREAMBLE:
            return False
        start = buf.find(PREAMBLE, 1, total)
        while start > 0:
            inner = self._frame_at(buf, start)
            if inner is None:
                return None
            if inner:
                end = start + inner
                if end == len(buf):
                    if not self._final:
                        return None
                    return True
                if buf[end] == PREAMBLE:
                    return True
            start = buf.find(PREAMBLE, start + 1, total)
        return False

    def _announced(self, buf: bytearray, start: int) -> tuple[int, int] | bool | None:
        """What the frame header at ``buf[start]`` (a preamble) announces: (header bytes,
        payload length); False if no frame can start there (a bus id no device has, a
        length beyond :attr:`max_length`); None if the header has not all arrived."""
        if len(buf) < start + 4:
            return None
        length, header = buf[start + 3], 4
        if length == 0xFF:
            if len(buf) < start + 6:
                return None
            length, header = (buf[start + 4] << 8) | buf[start + 5], 6
        if length > self.max_length or not valid_bus_id(buf[start + 1]):
            return False
        return header, length

    def _frame_at(self, buf: bytearray, start: int) -> int | None:
        """The length of the checksum-valid frame at ``buf[start]`` (0 if there is none
        there); None if its bytes have not all arrived (and may still)."""
        announced = self._announced(buf, start)
        if announced is None:
            return 0 if self._final else None
        if not announced:
            return 0
        header, length = announced
        total = header + length + 1
        if len(buf) < start + total:
            return 0 if self._final else None
        return 0 if sum(buf[start + 1:start + total]) & 0xFF else total

    def flush(self) -> list[Message]:
        """At the end of a stream: frames held back until what followed them was known, or
        hidden behind a false preamble whose announced length was never completed."""
        self._final = True
        try:
            out = self.feed(b"")
            while self._buffer:
                del self._buffer[:1]
                self.skipped_bytes += 1
                out += self.feed(b"")
        finally:
            self._final = False
            self._taken = None  # the stream has ended: nothing follows its last frame
        return out

    @property
    def pending(self) -> int:
        """Bytes held back waiting for the rest of a frame."""
        return len(self._buffer)


@functools.lru_cache(maxsize=64)
def _float_struct(size: int, fmt: int) -> struct.Struct:
    """Big-endian Float32 (``fmt`` 0) or Float64 (3) numbers filling ``size`` bytes."""
    return struct.Struct(f">{size // 4}f" if fmt == 0 else f">{size // 8}d")


def _values(data: bytes, fmt: int) -> np.ndarray:
    """Big-endian numbers of one number format (0 Float32, 1 FP12.20, 2 FP16.32, 3 Float64)."""
    if fmt in (0, 3):
        # struct reads a signalling NaN (corrupted bytes may spell one) as NaN, without the
        # warning numpy's cast gives, and is faster on an item's few numbers
        return np.array(_float_struct(len(data), fmt).unpack(data))
    if fmt == 1:  # FP12.20: signed 32-bit, 20 fractional bits
        return np.frombuffer(data, dtype=">i4") / 2.0**20
    # FP16.32: 4 bytes of fraction, then a signed 2-byte integer part
    words = np.frombuffer(data, dtype=np.uint8).reshape(-1, 6)
    fraction = words[:, :4].copy().view(">u4")[:, 0]
    integer = words[:, 4:].copy().view(">i2")[:, 0]
    return integer + fraction / 2.0**32


def _encode_values(values, fmt: int) -> bytes:
    values = np.asarray(values, dtype=float).ravel()
    if fmt == 0:
        return values.astype(">f4").tobytes()
    if fmt == 3:
        return values.astype(">f8").tobytes()
    if fmt == 1:
        return np.round(values * 2**20).astype(">i4").tobytes()
    integer = np.floor(values)
    fraction = np.round((values - integer) * 2**32)
    carry = fraction >= 2**32  # a fraction that rounds up to one
    integer, fraction = integer + carry, np.where(carry, 0, fraction)
    return b"".join(struct.pack(">Ih", int(f), int(i)) for f, i in zip(fraction, integer,
                                                                        strict=True))


def field_name(data_id: int) -> str:
    """Golden-style name of a data id, e.g. ``EulerAngles(EastNorthUp,Float32)``."""
    spec = ITEMS.get(data_id & 0xFFF0)
    if spec is None:
        return f"0x{data_id & 0xFFF0:04X}"
    if spec.kind != "numbers":
        return spec.name
    fmt = FORMATS[data_id & 0x0003]
    if spec.frame:
        return f"{spec.name}({COORDINATES.get(data_id & 0x000C, 'Unknown')},{fmt})"
    return f"{spec.name}({fmt})"


@dataclass
class MTData2:
    """The items of one MTData2 message.

    Attributes
    ----------
    values : dict
        Item name to its value: float ndarray for numbers (in the device's units: m/s^2,
        rad/s, normalised field, deg for Euler angles), int for integers, a dict for
        UTCTime, bytes for items kept as they are.
    ids : dict
        Item name to its full data id (number format and coordinate system included).
    unknown : list of int
        Data ids outside :data:`ITEMS`, skipped by their size (the frame stays valid).
    malformed : list of int
        Data ids of :data:`ITEMS` whose size their number format cannot have.
    truncated : bool
        The last item ran past the payload.
    """

    values: dict = field(default_factory=dict)
    ids: dict = field(default_factory=dict)
    unknown: list = field(default_factory=list)
    malformed: list = field(default_factory=list)
    truncated: bool = False

    @property
    def intact(self) -> bool:
        """Every item has the size the protocol gives it and the items fill the payload."""
        return not self.truncated and not self.malformed

    def get(self, name: str, default=None):
        return self.values.get(name, default)

    def __getitem__(self, name: str):
        return self.values[name]

    def __contains__(self, name: str) -> bool:
        return name in self.values


def decode_mtdata2(payload: bytes) -> MTData2:
    """The items of an MTData2 payload (see :class:`MTData2`); never raises."""
    out = MTData2()
    i = 0
    while i < len(payload):
        if i + 3 > len(payload):
            out.truncated = True
            break
        data_id = (payload[i] << 8) | payload[i + 1]
        size = payload[i + 2]
        data = payload[i + 3:i + 3 + size]
        i += 3 + size
        if len(data) < size:
            out.truncated = True
            break
        spec = ITEMS.get(data_id & 0xFFF0)
        if spec is None:
            out.unknown.append(data_id)
            continue
        if not spec.fits(data_id, size):
            out.malformed.append(data_id)
            continue
        out.ids[spec.name] = data_id
        if spec.kind == "numbers":
            out.values[spec.name] = _values(data, data_id & 0x0003)
        elif spec.kind == "integer":
            out.values[spec.name] = struct.unpack(spec.fmt, data)[0]
        elif spec.kind == "utc":
            ns, year, month, day, hour, minute, second, flags = struct.unpack(">IHBBBBBB", data)
            out.values[spec.name] = {"ns": ns, "year": year, "month": month, "day": day,
                                     "hour": hour, "minute": minute, "second": second,
                                     "flags": flags}
        else:
            out.values[spec.name] = bytes(data)
    return out


def encode_mtdata2(items: list[tuple[int, object]]) -> bytes:
    """An MTData2 payload from ``(data_id, value)`` pairs, the inverse of
    :func:`decode_mtdata2`: numbers as array-likes (the id's number format), integers as
    int, UTCTime as its dict, other items as bytes."""
    parts = []
    for data_id, value in items:
        spec = ITEMS.get(data_id & 0xFFF0)
        if spec is None or spec.kind in ("bytes", "variable"):
            data = bytes(value)
        elif spec.kind == "numbers":
            data = _encode_values(value, data_id & 0x0003)
        elif spec.kind == "integer":
            data = struct.pack(spec.fmt, int(value))
        else:
            data = struct.pack(">IHBBBBBB", *(value[k] for k in (
                "ns", "year", "month", "day", "hour", "minute", "second", "flags")))
        if len(data) > 255:
            raise ValueError(f"MTData2 item 0x{data_id:04X} of {len(data)} bytes (255 at most)")
        parts.append(struct.pack(">HB", data_id, len(data)) + data)
    return b"".join(parts)


MTDATA_ORIENTATION = {"quaternion": 4, "euler": 3, "matrix": 9}


def decode_mtdata(payload: bytes, *, temperature: bool = False, calibrated: bool = True,
                  orientation: str | None = None) -> dict:
    """Legacy MTData (MID 0x32) of older MT9/MTi devices, float32 output.

    The field order is fixed by the device's output mode: temperature, calibrated data
    (acc, gyr, mag), orientation (quaternion, Euler angles or matrix); a 2-byte sample
    counter follows when the payload has two bytes more than those floats.

    Raises
    ------
    ValueError
        When the payload length does not fit the mode (the bytes do not allow it).
    """
    layout = []
    if temperature:
        layout.append(("temperature", 1))
    if calibrated:
        layout += [("acc", 3), ("gyr", 3), ("mag", 3)]
    if orientation:
        layout.append(("orientation", MTDATA_ORIENTATION[orientation]))
    floats = sum(n for _, n in layout)
    if len(payload) not in (4 * floats, 4 * floats + 2):
        raise ValueError(f"MTData payload of {len(payload)} bytes does not fit the output "
                         f"mode ({4 * floats} or {4 * floats + 2} bytes)")
    values = struct.unpack(f">{floats}f", payload[:4 * floats])
    out, k = {}, 0
    for name, n in layout:
        out[name] = np.array(values[k:k + n])
        k += n
    if len(payload) == 4 * floats + 2:
        out["sample_counter"] = struct.unpack(">H", payload[4 * floats:])[0]
    return out


def output_configuration(items: list[tuple[int, int]]) -> bytes:
    """SetOutputConfiguration payload from ``(data_id, rate_hz)`` pairs (0xFFFF = max)."""
    return b"".join(struct.pack(">HH", data_id, rate) for data_id, rate in items)


def parse_output_configuration(payload: bytes) -> list[tuple[int, int]]:
    """``(data_id, rate)`` pairs of an output configuration payload."""
    return [struct.unpack(">HH", payload[i:i + 4]) for i in range(0, len(payload) - 3, 4)]


#: columns of ``armtrack xbus-decode``: source quantity and component index
DECODE_COLUMNS = {
    "packet_counter": ("PacketCounter", None), "sample_time_fine": ("SampleTimeFine", None),
    "acc_x": ("Acceleration", 0), "acc_y": ("Acceleration", 1), "acc_z": ("Acceleration", 2),
    "gyr_x": ("RateOfTurn", 0), "gyr_y": ("RateOfTurn", 1), "gyr_z": ("RateOfTurn", 2),
    "mag_x": ("MagneticField", 0), "mag_y": ("MagneticField", 1),
    "mag_z": ("MagneticField", 2),
    "quat_w": ("Quaternion", 0), "quat_x": ("Quaternion", 1), "quat_y": ("Quaternion", 2),
    "quat_z": ("Quaternion", 3),
}
_EXTRA = {"free_acc": ("FreeAcceleration", "xyz"), "delta_v": ("DeltaV", "xyz"),
          "delta_q": ("DeltaQ", "wxyz"), "euler": ("EulerAngles", "xyz"),
          "mat": ("RotationMatrix", "abcdefghi"), "temperature": ("Temperature", ("",)),
          "sample_time_coarse": ("SampleTimeCoarse", None), "status_word": ("StatusWord", None),
          "baro_pressure": ("BaroPressure", None)}


def packets_table(messages: list[Message]):
    """MTData2 messages as a DataFrame: :data:`DECODE_COLUMNS`, then other decoded fields.

    NaN where a packet lacks a field.
    """
    import pandas as pd

    rows = []
    for message in messages:
        if message.mid != MID["MTData2"]:
            continue
        items = decode_mtdata2(message.payload).values
        row = {}
        for column, (name, k) in DECODE_COLUMNS.items():
            value = items.get(name)
            row[column] = np.nan if value is None else (value if k is None else value[k])
        for prefix, (name, parts) in _EXTRA.items():
            value = items.get(name)
            if parts is None:
                row[prefix] = np.nan if value is None else value
                continue
            for k, part in enumerate(parts):
                column = f"{prefix}_{part}" if part else prefix
                row[column] = np.nan if value is None else value[k]
        rows.append(row)
    columns = list(DECODE_COLUMNS) + [c for c in (rows[0] if rows else {})
                                      if c not in DECODE_COLUMNS]
    return pd.DataFrame(rows, columns=columns)
