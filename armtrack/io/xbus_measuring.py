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
- its PacketCounter and SampleTimeFine advance together from the last frame taken: ``k``
  packets later the fine time (10 kHz ticks) is ``k`` sample periods later (the counter
  wraps at 2^16, the fine time at 2^32).  After three refused frames that agree with each
  other the stream re-anchors on them (the frame anchored on was the corrupted one).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from armtrack.io import xbus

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
#: DeltaQ per sample
LIMITS = {"Acceleration": 400.0, "FreeAcceleration": 400.0, "AccelerationHR": 400.0,
          "RateOfTurn": 70.0, "RateOfTurnHR": 70.0, "MagneticField": 1000.0, "DeltaV": 10.0,
          "DeltaQ": 1.01, "Quaternion": 1.01}
#: 10 kHz ticks of SampleTimeFine
FINE_TICKS_PER_S = 10_000
_COUNTER_WRAP, _FINE_WRAP = 1 << 16, 1 << 32
REANCHOR_FRAMES = 3


def plausible(items: xbus.MTData2) -> bool:
    """Finite motion values within :data:`LIMITS` (unit quaternions within 1 %)."""
    for name, limit in LIMITS.items():
        value = items.get(name)
        if value is None:
            continue
        if not np.all(np.isfinite(value)) or np.any(np.abs(value) > limit):
            return False
        if name in ("DeltaQ", "Quaternion") and abs(float(np.linalg.norm(value)) - 1) > 0.01:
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
        ``continuity``).
    """

    bus_id: int = xbus.MASTER
    rate: float | None = None
    refused: dict = field(default_factory=lambda: {"vocabulary": 0, "items": 0, "layout": 0,
                                                   "values": 0, "continuity": 0})
    _timed: bool = False
    _sightings: dict = field(default_factory=dict)
    _anchor: tuple | None = None
    _period: float | None = None
    _chain: list = field(default_factory=list)
    _refused_in_a_row: int = 0

    def __post_init__(self):
        self._reset()

    def _reset(self) -> None:
        self._anchor, self._chain, self._refused_in_a_row = None, [], 0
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
        if not items.intact:
            self.refused["items"] += 1
            return False, None
        if not self._same_layout(items):
            self.refused["layout"] += 1
            return False, None
        if not plausible(items):
            self.refused["values"] += 1
            return False, None
        if not self._continuous(items.get("PacketCounter"), items.get("SampleTimeFine")):
            self.refused["continuity"] += 1
            return False, None
        return True, items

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

    @staticmethod
    def _steps(earlier: tuple, later: tuple) -> tuple[int, int]:
        return ((later[0] - earlier[0]) % _COUNTER_WRAP, (later[1] - earlier[1]) % _FINE_WRAP)

    def _agrees(self, packets: int, ticks: int) -> bool:
        """``packets`` counter steps and ``ticks`` of fine time describe the same interval."""
        if packets == 0 or self._period is None:
            return False
        periods = int(round(ticks / self._period))
        tolerance = 1.0 + 1e-3 * ticks  # rates whose period is not a whole tick jitter by one
        return (periods >= 1 and periods % _COUNTER_WRAP == packets
                and abs(ticks - periods * self._period) <= tolerance)

    def _continuous(self, counter, fine) -> bool:
        if counter is None or fine is None:
            return True  # nothing to judge by
        here = (int(counter), int(fine))
        if self._anchor is None:
            self._anchor = here
            return True
        packets, ticks = self._steps(self._anchor, here)
        if self._period is None and packets and 10 <= ticks / packets <= FINE_TICKS_PER_S:
            self._period = ticks / packets  # 1 Hz to 1 kHz, learnt from the first packets
        if self._agrees(packets, ticks):
            self._anchor, self._chain, self._refused_in_a_row = here, [], 0
            return True
        # refused: if it and the frames refused just before agree with each other, the
        # anchor was the corrupted one
        self._refused_in_a_row += 1
        if self._chain and not self._agrees(*self._steps(self._chain[-1], here)):
            self._chain = []
        self._chain.append(here)
        if len(self._chain) >= REANCHOR_FRAMES:
            self._anchor, self._chain = here, []
        elif self._refused_in_a_row >= 4 * REANCHOR_FRAMES:
            self._reset()  # nothing agrees: a period learnt from a corrupted pair; start over
        return False
