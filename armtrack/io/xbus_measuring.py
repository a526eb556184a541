"""What a measuring Xsens device can send: the one place that decides whether a frame that
passed the 8-bit checksum is genuine.

The Xbus checksum passes 1 in 256 corrupted frames, and a 0xFA inside sample data can start
a false frame that would swallow the genuine ones after it.  A frame is taken only when

- it comes from the expected bus id, with a message id and payload length a measuring
  device sends (:data:`MEASUREMENT_MESSAGES`);
- for MTData2, its items tile the payload, every documented item has the size its number
  format gives it (:data:`armtrack.io.xbus.ITEMS`; undocumented items are skipped, not
  suspect), and the motion values are finite and within :data:`LIMITS`;
- its layout is the stream's: once frames have carried PacketCounter and SampleTimeFine, a
  frame without them is refused, and an item id outside the vocabulary is believed from
  its second sighting on (a corrupted id would otherwise drop an item unnoticed);
- its redundant outputs agree (RateOfTurn with DeltaQ, Acceleration with DeltaV, the field
  with the last one turned by DeltaQ: :mod:`armtrack.io.xbus_consistency`);
- its PacketCounter and SampleTimeFine advance together from the last data frame taken:
  ``m`` sample periods later (the fine time counts 10 kHz ticks and wraps at 2^32) the
  counter is ``m`` packets later (it wraps at 2^16), plus one for each event packet in
  between (the last data frame sent again, with its counter and sample time, is refused:
  it is one sample).  Event packets (a GNSS receiver's PVT and satellite records, which a real
  MTi-G-710 interleaves with its own counter value and the fix's time stamp, off the
  sample grid) carry no sampled quantity; they must come within a few packets and a second
  of the last data frame.  After three refused data frames that agree with each other the
  stream re-anchors on them (the frame anchored on was the corrupted one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from armtrack.io import xbus
from armtrack.io.xbus import FINE_TICKS_PER_S, FINE_WRAP
from armtrack.io.xbus_consistency import ValueConsistency

#: message id -> payload lengths a measuring device may send: data, errors (a code,
#: sometimes with detail), wake-up, and the replies to configuration commands
MEASUREMENT_MESSAGES = {
    xbus.MID["MTData2"]: range(1, xbus.XbusParser.max_length + 1),
    xbus.MID["Error"]: range(1, 6),
    xbus.MID["WakeUp"]: (0,),
    xbus.MID["GoToConfigAck"]: (0,),
    xbus.MID["GoToMeasurementAck"]: (0,),
    xbus.MID["DeviceID"]: (4, 8),
    xbus.MID["SetOutputConfigurationAck"]: range(0, 4 * 33, 4),
}
#: largest plausible magnitude of each component, in the device's units: twice the widest
#: measuring range of the MTi family (20 g, 2000 deg/s), and a field far beyond any magnet
#: a sensor survives whether it reports a.u. (about 1) or uT (about 50); DeltaV (m/s) and
#: DeltaQ per sample; Euler angles (deg: roll and yaw within +-180, pitch within +-90) and
#: a rotation matrix's elements (within +-1) by definition
LIMITS = {"Acceleration": 400.0, "FreeAcceleration": 400.0, "AccelerationHR": 400.0,
          "RateOfTurn": 70.0, "RateOfTurnHR": 70.0, "MagneticField": 1000.0, "DeltaV": 10.0,
          "DeltaQ": 1.01, "Quaternion": 1.01, "EulerAngles": 180.01, "RotationMatrix": 1.01}
_COUNTER_WRAP, _FINE_WRAP = 1 << 16, FINE_WRAP
REANCHOR_FRAMES = 3
#: data packets taken while the packet rate is learnt (rate not given); judged after
LEARNING_PACKETS = 8
#: quantities sampled on the device's grid: a packet without any is an event packet (GNSS
#: records; the barometer and thermometer run on their own slow clocks)
SAMPLED = {0x2010, 0x2020, 0x2030, 0x4010, 0x4020, 0x4030, 0x4040, 0x8020, 0x8030, 0x8040,
           0xA010, 0xA020, 0xC020, 0xD010}
#: how far (packets) an event packet may come after the last data frame
EVENT_PACKETS = 8


def is_event(items: xbus.MTData2) -> bool:
    """An MTData2 packet that carries no sampled quantity (GNSS records only)."""
    return not any(data_id & 0xFFF0 in SAMPLED for data_id in items.ids.values())


def plausible(items: xbus.MTData2) -> bool:
    """Finite motion values within :data:`LIMITS` (unit quaternions within 1 %)."""
    for name, limit in LIMITS.items():
        value = items.get(name)
        if value is None:
            continue
        # ndarray methods: np.all/np.any/norm's dispatch costs more than three numbers
        if not np.isfinite(value).all() or (np.abs(value) > limit).any():
            return False
        if name in ("DeltaQ", "Quaternion") and abs(math.sqrt(value @ value) - 1) > 0.01:
            return False
    return True


@dataclass
class MeasuringCheck:
    """Accepts or refuses checksum-valid frames of one measuring device.

    Parameters
    ----------
    bus_id : int
        0xFF for a device on its own port, 1 to 32 behind an Xbus Master.
    rate : float, optional
        Packet rate, Hz, if known; learnt from the first consecutive packets otherwise.

    Attributes
    ----------
    refused : dict
        Refused frames by reason (``vocabulary``, ``items``, ``layout``, ``values``,
        ``consistency``, ``continuity``).
    values : ValueConsistency
        The checks between the device's redundant outputs
        (:mod:`armtrack.io.xbus_consistency`).
    """

    bus_id: int = xbus.MASTER
    rate: float | None = None
    refused: dict = field(default_factory=lambda: {"vocabulary": 0, "items": 0, "layout": 0,
                                                   "values": 0, "consistency": 0,
                                                   "continuity": 0})
    values: ValueConsistency = field(default_factory=ValueConsistency)
    _timed: bool = False
    _sightings: dict = field(default_factory=dict)
    _anchor: tuple | None = None
    _period: float | None = None
    _chain: list = field(default_factory=list)
    _refused_in_a_row: int = 0
    _events: int = 0
    _learning: list = field(default_factory=list)
    _previous: tuple | None = None
    _untrusted: set = field(default_factory=set)
    _checked: bool = False  # an MTData2 frame has been checked

    def __post_init__(self):
        self._reset()

    def _reset(self) -> None:
        self._anchor, self._chain, self._refused_in_a_row, self._events = None, [], 0, 0
        self._previous = None
        self._period = FINE_TICKS_PER_S / self.rate if self.rate else None

    def check(self, message: xbus.Message) -> tuple[bool, xbus.MTData2 | None]:
        """(genuine, its decoded items if it is MTData2)."""
        if message.bus_id != self.bus_id or len(message.payload) not in MEASUREMENT_MESSAGES.get(
                message.mid, ()):
            self.refused["vocabulary"] += 1
            return False, None
        if message.mid != xbus.MID["MTData2"]:
            return True, None
        items = xbus.decode_mtdata2(message.payload)
        self._checked = True
        if not items.intact:
            self.refused["items"] += 1
            return False, None
        if not self._same_layout(items):
            self.refused["layout"] += 1
            return False, None
        if not plausible(items):
            self.refused["values"] += 1
            return False, None
        event = is_event(items)
        if not event and not self.values.check(items, self._period):
            self.refused["consistency"] += 1
            return False, None
        if not self._continuous(items.get("PacketCounter"), items.get("SampleTimeFine"),
                                event):
            self.refused["continuity"] += 1
            return False, None
        if not event:
            self.values.taken()
        return True, items

    @property
    def unjudged(self) -> bool:
        """No data frame to judge the next one against: the stream's start (before one
        that carries PacketCounter and SampleTimeFine is taken, while the rate is learnt)
        or a restart after nothing agreed.  The parser then confirms a frame by what
        follows it (:class:`armtrack.io.xbus.XbusParser`, ``unjudged``); a device that
        sends no counter and sample time is not judged by them, and its frames not held."""
        return self._anchor is None and (self._timed or not self._checked)

    def _same_layout(self, items: xbus.MTData2) -> bool:
        timed = "PacketCounter" in items and "SampleTimeFine" in items
        if self._timed and not timed:
            return False
        self._timed |= timed
        believed = True
        for data_id in set(items.unknown):
            self._sightings[data_id] = self._sightings.get(data_id, 0) + 1
            believed &= self._sightings[data_id] >= 2
        return believed

    @property
    def learning(self) -> bool:
        """Frames are being taken unjudged while the packet rate is learnt."""
        return self._period is None and bool(self._learning)

    def _learn(self) -> None:
        """The period from the median step of the first packets, then which of them lie on
        its grid (the others were corrupted frames taken while learning)."""
        steps = [self._steps(a, b) for a, b in
                 zip(self._learning[:-1], self._learning[1:], strict=True)]
        periods = [ticks / packets for packets, ticks in steps if 0 < packets < 100]
        period = float(np.median(periods)) if periods else 0.0
        if not 10 <= period <= FINE_TICKS_PER_S:  # 1 Hz to 1 kHz
            self._learning = self._learning[1:]
            return
        self._period = period
        first = self._learning[0]
        offsets = [(b[1] - first[1]) % _FINE_WRAP - period * ((b[0] - first[0]) % _COUNTER_WRAP)
                   for b in self._learning]
        grid = float(np.median(offsets))
        self._untrusted = {b for b, off in zip(self._learning, offsets, strict=True)
                           if abs(off - grid) > 1.0 + 1e-3 * abs(off)}
        trusted = [b for b in self._learning if b not in self._untrusted]
        self._anchor = trusted[-1] if trusted else None
        self._learning = []

    def finish_learning(self) -> None:
        """At the end of a stream shorter than the learning: judge what there is."""
        if self.learning:
            if len(self._learning) >= 3:
                self._learn()
            self._learning = []

    def take_learnt(self) -> set:
        """(counter, fine time) of frames taken while learning that proved off the grid,
        once; the caller drops their samples."""
        out, self._untrusted = self._untrusted, set()
        return out

    @staticmethod
    def _steps(earlier: tuple, later: tuple) -> tuple[int, int]:
        return ((later[0] - earlier[0]) % _COUNTER_WRAP, (later[1] - earlier[1]) % _FINE_WRAP)

    def _agrees(self, packets: int, ticks: int, events: int = 0) -> bool:
        """``packets`` counter steps and ``ticks`` of fine time describe the same interval,
        with ``events`` event packets seen in between (more may have been lost)."""
        if packets == 0 or self._period is None:
            return False
        periods = int(round(ticks / self._period))
        tolerance = 1.0 + 1e-3 * ticks  # rates whose period is not a whole tick jitter by one
        spare = (packets - periods) % _COUNTER_WRAP  # counter values taken by event packets
        # beyond one wrap of the counter the two cannot be checked against each other (and
        # a corrupted fine-time byte jumps by whole multiples of 2^16 periods): such a gap is
        # taken only by re-anchoring on frames that agree with each other
        return (1 <= periods < _COUNTER_WRAP and abs(ticks - periods * self._period) <= tolerance
                and spare <= events + periods // 8)

    def _continuous(self, counter, fine, event: bool = False) -> bool:
        if counter is None or fine is None:
            return True  # nothing to judge by
        here = (int(counter), int(fine))
        if event:
            if self._anchor is None:
                return True
            packets, _ = self._steps(self._anchor, here)
            ticks = (here[1] - self._anchor[1] + _FINE_WRAP // 2) % _FINE_WRAP - _FINE_WRAP // 2
            if 1 <= packets <= EVENT_PACKETS + self._events and abs(ticks) <= FINE_TICKS_PER_S:
                self._events += 1
                return True
            return False
        if here == (self._learning[-1] if self._period is None and self._learning
                    else self._anchor):
            # the last data frame again (a driver or a log replay sending a buffer twice):
            # one sample, and it must not count towards re-anchoring
            return False
        if self._period is None:
            # the rate is learnt from the first data packets: taken for now, judged once the
            # rate is known (see :meth:`take_learnt`)
            self._learning.append(here)
            if len(self._learning) >= LEARNING_PACKETS:
                self._learn()
            return True
        if self._anchor is None:
            self._anchor = here
            return True
        # against the last data frame taken, else the one before it (the last may have been
        # a corrupted frame that slipped through: it must not shut out the genuine ones)
        for anchor in (self._anchor, self._previous):
            if anchor is not None and self._agrees(*self._steps(anchor, here), self._events):
                self._previous = anchor if anchor is self._anchor else self._previous
                self._anchor, self._chain, self._refused_in_a_row, self._events = here, [], 0, 0
                return True
        # refused: if it and the frames refused just before agree with each other, the
        # anchor was the corrupted one
        self._refused_in_a_row += 1
        if self._chain and not self._agrees(*self._steps(self._chain[-1], here)):
            self._chain = []
        self._chain.append(here)
        if len(self._chain) >= REANCHOR_FRAMES:
            self._anchor, self._previous, self._chain = here, None, []
        elif self._refused_in_a_row >= 4 * REANCHOR_FRAMES:
            self._reset()  # nothing agrees: a period learnt from a corrupted pair; start over
        return False
