"""Value checks between a measuring Xsens device's redundant outputs.

A frame whose bytes were corrupted in a way the 8-bit checksum misses (1 in 256 of the
corrupted frames) keeps its item structure, its counter and its sample time when the
corrupted bytes lie in the values: :mod:`armtrack.io.xbus_measuring` cannot see it.  A device
that sends the increments beside the rates (the layout a recording configures,
:data:`armtrack.acquire.devices.RECORDING_OUTPUTS`, and the captured MTi-G-710's) says
most things twice, and the two must agree:

- ``rate``: RateOfTurn against the rate that turns the sensor by DeltaQ over the period;
- ``force``: Acceleration against DeltaV over the period;
- ``field``: MagneticField against the previous frame's field turned by DeltaQ (the field is
  fixed in the world, so in the sensor it turns against the sensor's own rotation), across
  lost packets with the turn over the gap from the rates either side.  Where no close frame
  vouches for a field (after a long gap, or when the frame before it had no close frame to
  agree with either), the frame is taken as doubtful and the frame after it decides: a
  field it disagrees with, while it agrees with the frame before the doubtful one, was the
  corrupted one, and its sample (held back by the stream until then,
  :class:`armtrack.acquire.devices.XbusStream`) is dropped.
- ``clock``: UTCTime against SampleTimeFine.  A device that stamps its samples with UTC
  gives a sample's UTC as its fine time plus the device's offset to UTC: the two advance by
  exactly the same time, across any number of lost packets (to the nanosecond over all 100
  frames of both real captures in ../shared/data/xbus); allowed :data:`PRECISION` and the
  drift learnt from the first frames (FLOOR_FACTOR x their median, s per s: 0 there, tens
  of ppm for a UTC that the device's crystal does not keep).  Judged only where the flags say
  the UTC is valid (:data:`UTC_VALID`: before a GNSS receiver has resolved it, a device's
  UTC may stand still or jump) and between frames whose flags are the same; a clock set
  anew (its offset stepped) shows as :data:`RELEARN_AFTER` frames in a row that agree with
  each other, and is believed from the last of them on.

A device reports the increments as integrals over the period and may report the rate and
the specific force as instants or as period means, so each relation is allowed, besides a
floor and the rounding of two Float32 numbers (:data:`ROUNDING` of their magnitude), a share
(the slope) of the smaller of the two quantities' changes since the last frame taken (a
period mean and an instant differ by about half the change over a period; a corrupted value
changes one of the two only).  The floor is learnt from the first :data:`LEARN_FRAMES` frames
that carry both (:data:`FLOOR_FACTOR` x their median disagreement, at least
:data:`PRECISION`: the rounding of the number format and the sensor's own noise set it).  The
slope is the whole change until :data:`SLOPE_FRAMES` frames that agreed have moved (a change
above the floor: a recording's still start shows nothing of it), then :data:`SLOPE_FACTOR` x
their median ratio of disagreement to change, at most 1: about half for an instant against a
period mean, next to nothing for twins from one integral, whose low bytes a corruption then
cannot change unseen.  Both are raised again if :data:`RELEARN_AFTER` frames in a row
disagree (corruption that slips through the checksum does not come in runs: the device's
outputs are then looser than learnt).

A device whose magnetometer updates slower than its packets (it repeats the last field, seen
as an exact repeat of all three components) is not judged by the ``field`` relation.

What this cannot see: a corrupted value that stays within the floor (a change below the
sensor's noise or the number format's rounding) and corruption of an output with no twin.
"""

from __future__ import annotations

import datetime
import math
from dataclasses import dataclass, field

import numpy as np

from armtrack.core.rotations import quat_from_rotvec_one, quat_rotate_one, quat_to_rotvec_one
from armtrack.io import xbus

#: frames a relation's floor is learnt from (taken unjudged meanwhile)
LEARN_FRAMES = 50
FLOOR_FACTOR = 5.0
SLOPE_FACTOR = 5.0
#: frames with a change above the floor a relation's slope is learnt from; until then the
#: twins may differ by the whole change (a start at rest shows nothing of it)
SLOPE_FRAMES = 50
#: the rounding of two Float32 twins, relative to their magnitude (a few units in the last
#: place: at large values it exceeds the floor learnt at rest)
ROUNDING = 8 * 2.0**-24
#: consecutive disagreements after which a relation's floor is raised
RELEARN_AFTER = 3
#: the least floor of each relation in the device's units: rad/s, m/s^2, field units.
#: ``rate``: a real MTi-G-710's RateOfTurn and the rate of its DeltaQ (Float32) agree within
#: 1.3e-9 rad/s (median 4.3e-10, ../shared/data/xbus capture 1: twins from one integral),
#: so the floor learnt there, 5 x that median, is the check's; coarser number formats
#: (FP12.20's DeltaQ: about 2e-4 rad/s at 100 Hz) and rates reported as instants show
#: their own disagreement in the frames the floor is learnt from
#: ``clock``, s: a tenth of a microsecond (the captures' UTC and fine time agree exactly; a
#: corrupted nanosecond byte of UTCTime changes it by 1 ns to 0.25 s)
PRECISION = {"rate": 1e-9, "force": 1e-5, "field": 1e-4, "clock": 1e-7}
#: the most periods a field is carried over lost packets for the field check, and the
#: margin on the error of the turn assumed over them (measured on the simulator's arm:
#: within the floor and once that error up to 20 periods, beyond it at 30)
FIELD_GAP = 10
SPREAD_FACTOR = 2.0
#: beyond FIELD_GAP and up to FAR_FIELD_GAP periods, only a field off by more than this
#: fraction of its magnitude is refused (a corrupted high byte)
FAR_FIELD_GAP, FAR_FIELD_ERROR = 50, 0.5
RELATIONS = tuple(PRECISION)
#: the UTCTime flag of a valid UTC (the u-blox NAV-TIMEUTC validity bits an MTi-G passes on:
#: 0x01 time of week, 0x02 week number, 0x04 UTC; the captures send 0x37)
UTC_VALID = 0x04
_NS_PER_TICK = 1_000_000_000 // xbus.FINE_TICKS_PER_S
_NS_PER_DAY = 86_400 * 1_000_000_000


def utc_nanoseconds(utc: dict | None) -> int | None:
    """A decoded UTCTime as nanoseconds since 0001-01-01 (an integer: exact), None when
    its date does not exist."""
    try:
        day = datetime.date(utc["year"], utc["month"], utc["day"]).toordinal()
    except (ValueError, TypeError, KeyError):
        return None
    seconds = (utc["hour"] * 60 + utc["minute"]) * 60 + utc["second"]
    return day * _NS_PER_DAY + seconds * 1_000_000_000 + utc["ns"]


def _ticks(frame: _Frame, earlier: _Frame) -> int:
    """Fine-time ticks from ``earlier`` to ``frame`` (the fine time wraps at 2^32)."""
    return (frame.fine - earlier.fine) % xbus.FINE_WRAP


def _clock_disagreement(frame: _Frame, earlier: _Frame) -> float:
    """How much more UTC than fine time passed from ``earlier`` to ``frame``, s (in
    integers until the end: exact)."""
    return ((frame.utc[0] - earlier.utc[0]) - _ticks(frame, earlier) * _NS_PER_TICK) * 1e-9


def _turn_against(delta_q, vector) -> np.ndarray:
    """A world-fixed vector (3,) as the sensor sees it after turning by ``delta_q`` (4,)."""
    w, x, y, z = delta_q
    return np.array(quat_rotate_one((w, -x, -y, -z), vector))


@dataclass
class _Relation:
    learnt: list = field(default_factory=list)
    floor: float | None = None
    slope: float = 1.0
    #: (disagreement, change) of frames taken while the slope is unsettled and the sensor
    #: moves (a change above the floor)
    moving: list = field(default_factory=list)
    slope_settled: bool = False
    in_a_row: int = 0
    raised: int = 0
    off: bool = False  # found not to hold for this device
    #: ``clock``: frames refused in a row that agree with each other (a clock set anew)
    chain: list = field(default_factory=list)

    def learn_slope(self, disagreement: float, change: float | None) -> None:
        """Count a frame that agreed towards the slope; settle it after
        :data:`SLOPE_FRAMES` moving ones: :data:`SLOPE_FACTOR` x their median ratio of
        disagreement to change, at most 1 (about half for an instant against a period
        mean; the rounding for twins from one integral)."""
        if self.slope_settled or not change or change <= self.floor:
            return
        self.moving.append((disagreement, change))
        if len(self.moving) >= SLOPE_FRAMES:
            pairs = np.array(self.moving)
            self.slope = min(1.0, SLOPE_FACTOR * float(np.median(pairs[:, 0] / pairs[:, 1])))
            self.moving, self.slope_settled = [], True


@dataclass
class _Frame:
    """What a data frame said, with the twins derived from its increments."""

    fine: int | None
    values: dict
    twins: dict
    vouched: bool = False  # its field agreed with a frame before it
    #: taken although no close frame's field agreed with it: the frame after it decides
    #: (:meth:`ValueConsistency.doubtful_fine`)
    doubtful: bool = False
    #: a valid UTCTime: (nanoseconds, or None for a date that does not exist; flags)
    utc: tuple | None = None


@dataclass
class ValueConsistency:
    """Judges the values of one device's data frames against each other (module docstring).

    Attributes
    ----------
    refused : dict
        Frames refused by each relation (``rate``, ``force``, ``field``, ``clock``).
    relations : dict
        Each relation's learnt floor and slope, and how often the floor was raised.
    """

    refused: dict = field(default_factory=lambda: dict.fromkeys(RELATIONS, 0))
    relations: dict = field(default_factory=lambda: {r: _Relation() for r in RELATIONS})
    #: the last two frames taken, latest last (a corrupted frame that slipped through must
    #: not shut out the genuine ones after it)
    _taken: list = field(default_factory=list)
    _pending: _Frame | None = None
    #: the frames the pending one is judged against: ``_taken``, less a doubtful last frame
    #: the pending one refutes
    _against: list = field(default_factory=list)
    #: whether the pending frame refutes a doubtful last frame (None: there is none)
    _refutes: bool | None = None
    #: fine times of taken frames refuted since :meth:`take_refuted` was last called
    _refuted: set = field(default_factory=set)

    def check(self, items: xbus.MTData2, period_ticks: float | None) -> bool:
        """Whether a data frame's values agree, ``period_ticks`` 10-kHz ticks between
        packets (None while unknown: nothing is judged).  Call :meth:`taken` when the frame
        is taken in the end."""
        values = {name: items.get(name) for name in
                  ("RateOfTurn", "Acceleration", "MagneticField", "DeltaQ", "DeltaV")}
        values = {k: None if v is None else np.asarray(v, dtype=float) for k, v in values.items()}
        fine = items.get("SampleTimeFine")
        utc = items.get("UTCTime")
        valid = utc is not None and int(utc.get("flags", 0)) & UTC_VALID
        frame = _Frame(None if fine is None else int(fine), values, {},
                       utc=(utc_nanoseconds(utc), utc["flags"]) if valid else None)
        self._pending, self._against, self._refutes = frame, self._taken, None
        if period_ticks is None or not period_ticks > 0:
            return True
        period = period_ticks / xbus.FINE_TICKS_PER_S
        q = values["DeltaQ"]
        if values["RateOfTurn"] is not None and q is not None:
            frame.twins["rate"] = np.array(quat_to_rotvec_one(q)) / period
        if values["Acceleration"] is not None and values["DeltaV"] is not None:
            frame.twins["force"] = values["DeltaV"] / period
        if self._taken and self._taken[-1].doubtful:
            self._refutes = self._refuted_by(frame, period_ticks)
            if self._refutes:  # judged as if the corrupted frame had never come
                self._against = self._taken[:-1]
        last = self._against[-1] if self._against else None
        verdicts = {}
        for name, quantity in (("rate", "RateOfTurn"), ("force", "Acceleration")):
            if name in frame.twins:
                verdicts[name] = self._judge(name, values[quantity], frame.twins[name],
                                             *self._previous(last, quantity, name))
        if values["MagneticField"] is not None and q is not None:
            verdicts["field"] = self._judge_field(frame, period_ticks)
        if frame.utc is not None and frame.fine is not None:
            verdicts["clock"] = self._judge_clock(frame)
        for name, verdict in verdicts.items():
            if not verdict:
                self.refused[name] += 1
        return all(verdicts.values())

    def _judge_field(self, frame: _Frame, period_ticks: float) -> bool:
        """The field against each recent frame it can be predicted from: taken if it agrees
        with one; refused if not and one of them was itself vouched for (a frame that
        agreed with a close predecessor, within :data:`FIELD_GAP` periods); taken,
        unvouched, when none was (the frame before may be the corrupted one), unless a frame
        across the gap before them finds it grossly off."""
        relation = self.relations["field"]
        field_now = frame.values["MagneticField"]
        last = self._against[-1] if self._against else None
        if (not relation.off and last is not None
                and np.array_equal(field_now, last.values.get("MagneticField"))):
            # the very same field twice: the device holds its field between slower updates
            # (a magnetometer slower than the packet rate), or quantises it coarsely; a noisy
            # field never repeats in all three components.  Not judged then.
            relation.off = True
        if relation.off:
            return True
        # the latest frame first, as every judgement below tries it first
        latest = None if last is None else self._predicted_field(frame, last, period_ticks)
        if (relation.floor is not None and latest is not None and not latest[2]
                and self._judge("field", field_now, latest[0], spread=latest[1], count=False)):
            # the usual case: the latest frame is close and agrees, the verdict the full
            # judgement gives (it stops there), without predicting from the frames before
            frame.vouched = True
            return True
        predictions = [(latest, last.vouched)] if last is not None else []
        predictions += [(self._predicted_field(frame, earlier, period_ticks), earlier.vouched)
                        for earlier in reversed(self._against[:-1])]
        predictions = [(p, vouched) for p, vouched in predictions if p is not None]
        if not predictions:
            return True
        # a frame across many lost packets predicts only gross errors: agreeing with it
        # says nothing where a nearer frame predicts the field closely
        by_distance = {False: [], True: []}
        for (twin, spread, far), vouched in predictions:
            by_distance[far].append(((twin, spread), vouched))
        near = bool(by_distance[False])
        predictions = by_distance[False] or by_distance[True]
        if relation.floor is None:  # learning: judged against the latest
            (twin, spread), _ = predictions[0]
            frame.vouched = True
            return self._judge("field", field_now, twin, spread=spread)
        # only a close prediction vouches for a field: one across many lost packets lets a
        # corrupted field pass, and the genuine frames after it would be refused by it
        if any(self._judge("field", field_now, twin, spread=spread, count=False)
               for (twin, spread), _ in predictions):
            # agreeing with a frame across many lost packets only: the frame after decides
            frame.vouched, frame.doubtful = near, not near
            return True
        if not any(vouched for _, vouched in predictions):
            # the close frames may be the corrupted ones: a frame across the gap before
            # them still refuses a field grossly off; taken, the frame after it decides
            far = by_distance[True] if near else []
            frame.doubtful = not far or any(self._judge("field", field_now, twin,
                                                        spread=spread, count=False)
                                            for (twin, spread), _ in far)
            return frame.doubtful
        (twin, spread), _ = predictions[-1]
        agrees = self._judge("field", field_now, twin, spread=spread)
        frame.vouched = agrees and near
        return agrees

    def _judge_clock(self, frame: _Frame) -> bool:
        """UTCTime against the fine time, from each of the last two frames taken with the same
        UTCTime flags: taken if it agrees with one (module docstring)."""
        relation = self.relations["clock"]
        if frame.utc[0] is None:  # a date that does not exist
            return relation.floor is None
        references = [earlier for earlier in reversed(self._against)
                      if earlier.utc is not None and earlier.utc[0] is not None
                      and earlier.fine is not None and earlier.utc[1] == frame.utc[1]]
        if not references:
            return True
        if relation.floor is None:
            ticks = _ticks(frame, references[0])
            if ticks == 0:  # the fine time of the frame before: no drift to learn from it
                return True  # (the counter's continuity judges such a frame)
            # how fast the UTC runs against the fine time: 0 on the captures (their UTC is
            # the fine time plus an offset); a UTC kept by a GNSS receiver would drift from
            # the device's crystal by tens of ppm
            relation.learnt.append(abs(_clock_disagreement(frame, references[0]))
                                   / (ticks / xbus.FINE_TICKS_PER_S))
            if len(relation.learnt) >= LEARN_FRAMES:
                relation.floor = PRECISION["clock"]
                relation.slope = FLOOR_FACTOR * float(np.median(relation.learnt))
                relation.learnt = []
            return True
        if any(self._clock_agrees(frame, earlier) for earlier in references):
            relation.chain = []
            return True
        # refused, unless the frames refused just before it agree with it: the device's
        # clock was set anew (a corrupted UTCTime does not come in runs)
        if relation.chain and not self._clock_agrees(frame, relation.chain[-1]):
            relation.chain = []
        relation.chain.append(frame)
        if len(relation.chain) >= RELEARN_AFTER:  # ``raised`` counts the clock's re-sets
            relation.chain, relation.raised = [], relation.raised + 1
            return True
        return False

    def _clock_agrees(self, frame: _Frame, earlier: _Frame) -> bool:
        """UTC and fine time advanced together from ``earlier``: within the floor and the
        drift learnt (the relation's slope, s per s) over the time between them."""
        relation = self.relations["clock"]
        return (abs(_clock_disagreement(frame, earlier)) <= relation.floor
                + relation.slope * _ticks(frame, earlier) / xbus.FINE_TICKS_PER_S)

    def taken(self) -> None:
        """The frame last checked was taken: later frames are judged against it (and a
        doubtful frame before it is settled: refuted or kept)."""
        if self._refutes is not None:
            doubtful = self._taken[-1]
            doubtful.doubtful = False
            if self._refutes:
                self._refuted.add(doubtful.fine)
                self.refused["field"] += 1
        self._taken, self._refutes = (self._against + [self._pending])[-2:], None

    @property
    def doubtful_fine(self) -> int | None:
        """The SampleTimeFine of the last frame taken while the frame after it has yet to
        decide whether it was corrupted (no close frame vouched for its field: it agreed
        only with a frame across many lost packets, or it disagreed with close frames none
        of which had been vouched for, so that either it or they were corrupted); None when
        there is none.  A stream holds its sample back until then (:meth:`take_refuted`)."""
        last = self._taken[-1] if self._taken else None
        return last.fine if last is not None and last.doubtful else None

    def release_doubt(self) -> None:
        """At the end of a stream: no frame comes to decide, so a doubtful frame is kept."""
        if self._taken:
            self._taken[-1].doubtful = False

    def take_refuted(self) -> set:
        """SampleTimeFine of the frames taken and then refuted by the frame after them,
        once: the caller drops their samples."""
        out, self._refuted = self._refuted, set()
        return out

    def _refuted_by(self, frame: _Frame, period_ticks: float) -> bool:
        """Whether ``frame`` shows the doubtful last frame taken to be the corrupted one:
        its field disagrees with the doubtful frame's and agrees with the one before it,
        each predicted with the turn from the rates either side and its margin, even across
        more than FIELD_GAP periods (the two predictions share most of their gap, so a turn
        mispredicted over it misleads both alike: two frames that agree across the doubtful
        one outvote it).  Where it agrees with neither, nothing is decided and the doubtful
        frame is kept."""
        relation = self.relations["field"]
        field_now = frame.values["MagneticField"]
        if relation.off or relation.floor is None or field_now is None \
                or frame.values["DeltaQ"] is None:
            return False
        doubtful, *before = reversed(self._taken)
        from_doubtful = self._predicted_field(frame, doubtful, period_ticks, gross=False)
        if from_doubtful is None or self._judge(
                "field", field_now, from_doubtful[0], spread=from_doubtful[1], count=False):
            return False  # too far from it to tell, or it agrees: the doubtful one stays
        for earlier in before:
            prediction = self._predicted_field(frame, earlier, period_ticks, gross=False)
            if prediction is not None and self._judge("field", field_now, prediction[0],
                                                      spread=prediction[1], count=False):
                return True
        return False

    @staticmethod
    def _previous(last: _Frame | None, quantity: str, name: str) -> tuple:
        if last is None or last.values.get(quantity) is None or name not in last.twins:
            return None, None
        return last.values[quantity], last.twins[name]

    @staticmethod
    def _predicted_field(frame: _Frame, earlier: _Frame, period_ticks: float, *,
                         gross: bool = True):
        """The field this frame should read, turned from ``earlier``'s by the sensor's turn
        since, how far off that turn may be, and whether ``earlier`` lies beyond
        :data:`FIELD_GAP` periods (a prediction of gross errors only, unless ``gross`` is
        False: then with the margin of the turn computed as for a close frame); None when
        too far apart."""
        field_then = earlier.values.get("MagneticField")
        if field_then is None or frame.fine is None or earlier.fine is None:
            return None
        ticks = (frame.fine - earlier.fine) % xbus.FINE_WRAP
        periods = int(round(ticks / period_ticks))
        off_grid = abs(ticks - periods * period_ticks) > 1.0 + 1e-3 * ticks
        if not 1 <= periods <= FAR_FIELD_GAP or off_grid:
            return None
        far = periods > FIELD_GAP
        spread = 0.0
        if periods > 1:
            # the lost packets' turn, from the rates either side: its error grows with the
            # change of rate over the gap
            now, before = frame.twins.get("rate"), earlier.twins.get("rate")
            if now is None or before is None:
                return None
            gap = (periods - 1) * period_ticks / xbus.FINE_TICKS_PER_S
            field_then = _turn_against(quat_from_rotvec_one(0.5 * (now + before) * gap),
                                       field_then)
            spread = SPREAD_FACTOR * math.hypot(*field_then) * gap * math.hypot(*(now - before))
            if far and gross:  # too far to trust the turn: only a gross error shows
                spread = max(spread, FAR_FIELD_ERROR * math.hypot(*field_then))
        return _turn_against(frame.values["DeltaQ"], field_then), spread, far

    def _judge(self, name: str, value, twin, previous=None, previous_twin=None, *,
               spread: float = 0.0, count: bool = True) -> bool:
        """Whether ``value`` agrees with ``twin``; ``count``: a disagreement counts towards
        raising the floor (the last chance a frame has)."""
        relation = self.relations[name]
        # ndarray methods, not np.max: the same reductions without numpy's dispatch, which
        # costs more than the arithmetic on three numbers
        disagreement = float(np.abs(value - twin).max())
        if not math.isfinite(disagreement):
            return False
        change = None
        if previous is not None and previous_twin is not None:
            change = min(float(np.abs(value - previous).max()),
                         float(np.abs(twin - previous_twin).max()))
        if relation.floor is None:
            relation.learnt.append((disagreement, change or 0.0))
            if len(relation.learnt) >= LEARN_FRAMES:
                learnt = np.array(relation.learnt)
                relation.floor = max(PRECISION[name],
                                     FLOOR_FACTOR * float(np.median(learnt[:, 0])))
                # how much of a change the two quantities may differ by, from the frames
                # that move (these first ones, and later ones until there are enough)
                for pair in learnt:
                    relation.learn_slope(*pair)
                relation.learnt = []
            return True
        if change is None and name != "field" and relation.slope > 0.05:
            # the twins differ by part of the change since the last frame, and the last
            # frame taken lacks one of them (items at different rates): nothing to go by
            return True
        rounding = ROUNDING * max(float(np.abs(value).max()), float(np.abs(twin).max()))
        allowed = (relation.floor + spread + rounding
                   + (relation.slope * change if change else 0.0))
        if disagreement <= allowed:
            relation.in_a_row = 0
            if count:
                relation.learn_slope(disagreement, change)
            return True
        if not count:
            return False
        relation.in_a_row += 1
        if relation.in_a_row >= RELEARN_AFTER:
            relation.floor = max(relation.floor, FLOOR_FACTOR * disagreement)
            # looser than learnt: the slope learnt again, from the whole change meanwhile
            relation.slope, relation.moving, relation.slope_settled = 1.0, [], False
            relation.in_a_row, relation.raised = 0, relation.raised + 1
            return True
        return False
