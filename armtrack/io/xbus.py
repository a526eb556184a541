"""The Xsens Xbus protocol: frames, a resynchronising stream parser, MTData2 and MTData.

Frame: preamble 0xFA, bus id (0xFF for the master device), message id, length (one byte;
0xFF announces a 2-byte big-endian extended length), payload, checksum; all bytes after the
preamble, checksum included, sum to 0 modulo 256.

MTData2 (MID 0x36) payloads are a sequence of items: a 2-byte data id, a 1-byte size and
the data (big-endian).  ``id & 0x0003`` is the number format (float32, FP12.20, FP16.32,
float64) and ``id & 0x000C`` the coordinate system (ENU, NED, NWU); ``id & 0xFFF0`` the
quantity.  Unknown items are skipped by their size.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

PREAMBLE = 0xFA
MASTER = 0xFF

MID = {
    "ReqDID": 0x00, "DeviceID": 0x01, "GoToMeasurement": 0x10, "GoToMeasurementAck": 0x11,
    "GoToConfig": 0x30, "GoToConfigAck": 0x31, "MTData": 0x32, "MTData2": 0x36, "WakeUp": 0x3E,
    "Error": 0x42, "SetOutputConfiguration": 0xC0, "SetOutputConfigurationAck": 0xC1,
    "ReqOutputConfiguration": 0xC0,
}

#: quantity (id & 0xFFF0) -> (name, component labels or None for an integer/raw field)
QUANTITIES = {
    0x0810: ("Temperature", ("",)),
    0x1010: ("UTCTime", None),
    0x1020: ("PacketCounter", None),
    0x1060: ("SampleTimeFine", None),
    0x1070: ("SampleTimeCoarse", None),
    0x2010: ("Quaternion", ("Q0", "Q1", "Q2", "Q3")),
    0x2020: ("RotationMatrix", tuple("ABCDEFGHI")),
    0x2030: ("EulerAngles", ("X", "Y", "Z")),
    0x3010: ("BaroPressure", None),
    0x4010: ("DeltaV", ("X", "Y", "Z")),
    0x4020: ("Acceleration", ("X", "Y", "Z")),
    0x4030: ("FreeAcceleration", ("X", "Y", "Z")),
    0x8020: ("RateOfTurn", ("X", "Y", "Z")),
    0x8030: ("DeltaQ", ("Q0", "Q1", "Q2", "Q3")),
    0xC020: ("MagneticField", ("X", "Y", "Z")),
    0xE010: ("StatusByte", None),
    0xE020: ("StatusWord", None),
}
FORMATS = {0: "Float32", 1: "Fp1220", 2: "Fp1632", 3: "Float64"}
COORDINATES = {0x0: "EastNorthUp", 0x4: "NorthEastDown", 0x8: "NorthWestUp"}
_INTEGER_FIELDS = {0x1020: ">H", 0x1060: ">I", 0x1070: ">I", 0x3010: ">I", 0xE010: ">B",
                   0xE020: ">I"}
_VALUE_SIZE = {0: 4, 1: 4, 2: 6, 3: 8}
#: byte sizes of the fixed-size items (integers and UTCTime)
_FIELD_SIZE = {q: struct.calcsize(f) for q, f in _INTEGER_FIELDS.items()} | {0x1010: 12}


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
    """

    max_length: int = 4096
    validate: object = None  # optional callable(Message) -> bool, a check beyond the checksum
    frames: int = 0
    checksum_errors: int = 0
    skipped_bytes: int = 0
    _buffer: bytearray = field(default_factory=bytearray)

    def feed(self, data: bytes) -> list[Message]:
        """Add bytes; return the messages completed by them."""
        self._buffer += data
        out = []
        buf = self._buffer
        while True:
            start = buf.find(PREAMBLE)
            if start < 0:
                self.skipped_bytes += len(buf)
                buf.clear()
                break
            if start:
                self.skipped_bytes += start
                del buf[:start]
            if len(buf) < 4:
                break
            length, header = buf[3], 4
            if length == 0xFF:
                if len(buf) < 6:
                    break
                length, header = (buf[4] << 8) | buf[5], 6
            if length > self.max_length or not valid_bus_id(buf[1]):  # a stray 0xFA
                self.skipped_bytes += 1
                del buf[:1]
                continue
            total = header + length + 1
            if len(buf) < total:
                break
            frame = bytes(buf[:total])
            if sum(frame[1:]) & 0xFF:
                self.checksum_errors += 1
                self.skipped_bytes += 1
                del buf[:1]  # resynchronise on a later preamble (maybe inside this frame)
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
        return out

    def flush(self) -> list[Message]:
        """At the end of a stream: frames hidden behind a false preamble whose announced
        length was never completed."""
        out = []
        while self._buffer:
            del self._buffer[:1]
            self.skipped_bytes += 1
            out += self.feed(b"")
        return out

    @property
    def pending(self) -> int:
        """Bytes held back waiting for the rest of a frame."""
        return len(self._buffer)


def _fixed(raw: bytes, fmt: int) -> float:
    if fmt == 1:  # FP12.20: signed 32-bit, 20 fractional bits
        return struct.unpack(">i", raw)[0] / 2**20
    # FP16.32: 4 bytes fraction then a signed 2-byte integer part
    fraction, integer = struct.unpack(">Ih", raw)
    return integer + fraction / 2**32


def _values(data: bytes, fmt: int) -> list[float]:
    size = _VALUE_SIZE[fmt]
    if fmt == 0:
        return list(struct.unpack(f">{len(data) // 4}f", data))
    if fmt == 3:
        return list(struct.unpack(f">{len(data) // 8}d", data))
    return [_fixed(data[i:i + size], fmt) for i in range(0, len(data), size)]


def field_name(data_id: int) -> str:
    """Golden-style name of a data id, e.g. ``EulerAngles(EastNorthUp,Float32)``."""
    quantity = data_id & 0xFFF0
    name, labels = QUANTITIES.get(quantity, (f"0x{quantity:04X}", None))
    if labels is None:
        return name
    fmt = FORMATS[data_id & 0x0003]
    if quantity in (0x2010, 0x2020, 0x2030):  # orientations carry their reference frame
        return f"{name}({COORDINATES.get(data_id & 0x000C, 'Unknown')},{fmt})"
    return f"{name}({fmt})"


def decode_mtdata2(payload: bytes) -> dict:
    """Items of an MTData2 payload.

    Returns
    -------
    dict
        Quantity name (``"Acceleration"``, ``"PacketCounter"``, ...) to its value: a float
        array for vectors, an int for counters/status, a dict for UTCTime; plus
        ``"_ids"`` (quantity name to full data id) and ``"_unknown"`` (ids skipped).
    """
    out: dict = {"_ids": {}, "_unknown": []}
    i = 0
    while i + 3 <= len(payload):
        data_id = (payload[i] << 8) | payload[i + 1]
        size = payload[i + 2]
        data = payload[i + 3:i + 3 + size]
        i += 3 + size
        if len(data) < size:
            out["_truncated"] = True
            break
        quantity = data_id & 0xFFF0
        if quantity not in QUANTITIES:
            out["_unknown"].append(data_id)
            continue
        name, labels = QUANTITIES[quantity]
        expected = _FIELD_SIZE.get(quantity)
        if expected is not None and size != expected:  # a size no device sends: corrupted
            out["_unknown"].append(data_id)
            continue
        out["_ids"][name] = data_id
        if quantity in _INTEGER_FIELDS:
            out[name] = struct.unpack(_INTEGER_FIELDS[quantity], data)[0]
        elif quantity == 0x1010:
            ns, year, month, day, hour, minute, second, flags = struct.unpack(">IHBBBBBB", data)
            out[name] = {"ns": ns, "year": year, "month": month, "day": day, "hour": hour,
                         "minute": minute, "second": second, "flags": flags}
        else:
            if size % _VALUE_SIZE[data_id & 0x0003]:
                out["_unknown"].append(data_id)
                out["_ids"].pop(name)
                continue
            values = _values(data, data_id & 0x0003)
            if len(values) != len(labels):
                out["_unknown"].append(data_id)
                continue
            out[name] = np.array(values)
    return out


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
        items = decode_mtdata2(message.payload)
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
