"""Checks of an IMU recording before tracking, whole or one chunk at a time.

:class:`ImuChecks` accumulates what the checks need (each triad's extremes and how many
samples sit at them, the time steps, the start window) over the chunks of a recording, so
that a day-long recording read in windows gets the same errors and warnings as one read
whole.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.io import bids
from armtrack.tracking import calibration

#: a triad counts as saturated when more than this fraction of its samples (and at least 3)
#: sit at its extreme value
SATURATION_FRACTION = 0.001
KINDS = (("gyroscope", "gyr"), ("accelerometer", "acc"))
#: rad: a sensor's x axis further than this from the downward vertical in a still start is
#: not along a hanging bone (the realistic simulator's relaxed start with strap tilt: up to
#: 20 deg on the forearm; an axis mixed up is 90 deg off, one reversed 180)
HANGING_LIMIT = np.deg2rad(45.0)
#: the upper-arm sensor turning this many times as fast as the forearm's (RMS after the
#: static start) says the two are swapped: the forearm turns with the upper arm and about
#: the elbow besides (upper / forearm on the simulator's tasks, both profiles, 6 subjects:
#: 0.02-0.03 forearm rotation, 0.39-0.44 the λ calibration, 0.46-0.60 reaching, 0.59-0.84
#: the shoulder's rotation test, 0.78-1.04 shrugging, 0.92-1.12 rectangles, 1.09-1.24
#: circles; IMUs from the real wheelchair-racing markers 0.82; swapped, forearm rotation
#: reads over 30, the λ calibration 2.3-2.6, 20-s reaching 1.7-2.2, but 6-min reaching with
#: its pauses and sway 1.4-1.5: a swap is caught where it is clear, not always)
SWAPPED_RATE_RATIO = 1.5
#: rad/s RMS: below this the upper arm hardly moved, and the ratio says nothing
MOVING_RATE = np.deg2rad(10.0)


@dataclass
class _TriadExtremes:
    """Running per-axis extremes of one triad and the samples found at them."""

    highest: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    lowest: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    at_highest: np.ndarray = field(default_factory=lambda: np.zeros(3, dtype=np.int64))
    at_lowest: np.ndarray = field(default_factory=lambda: np.zeros(3, dtype=np.int64))

    def update(self, data: np.ndarray) -> None:
        for name, reduce, better in (("highest", np.fmax, np.greater),
                                     ("lowest", np.fmin, np.less)):
            extreme = reduce.reduce(data, axis=0)  # NaN only for an all-NaN axis
            hits = np.sum(data == extreme, axis=0)
            known = getattr(self, name)
            count = getattr(self, f"at_{name}")
            replace = np.isnan(known) | better(extreme, known)
            same = extreme == known
            count[:] = np.where(replace, hits, np.where(same, count + hits, count))
            known[:] = np.where(replace & ~np.isnan(extreme), extreme, known)


class ImuChecks:
    """Validate an IMU recording for tracking, fed whole or in consecutive chunks.

    Errors (ArmtrackError, raised by :meth:`update` or :meth:`finish`): a missing sensor or
    ACCEL/GYRO channel, fewer than 2 s of data, a time column that disagrees with the
    sampling rate, a triad with no finite sample, a constant (stuck) triad.  Warnings (by
    :meth:`finish`): no magnetometer (6D, heading drifts), a constant axis, saturated samples
    (many samples at the same extreme value), a non-static start, an upper-arm sensor that
    turns much faster than the forearm's (:data:`SWAPPED_RATE_RATIO`: the two swapped).

    Parameters
    ----------
    points : sequence of str
        Tracked points that must be IMUs.
    """

    def __init__(self, points=("upper_arm", "forearm")):
        self.points = tuple(points)
        self.samples = 0
        self._extremes: dict[tuple[str, str], _TriadExtremes] = {}
        self._finite: dict[tuple[str, str], bool] = {}
        self._start: dict[str, calibration.StartWindow] = {}
        self._has_mag: dict[str, bool] = {}
        self._last_time: float | None = None
        self._source = "recording"
        self._fs = None
        #: per point: the sum of squared rates (rad^2/s^2) after the static start, and rows
        self._rate_energy: dict[str, float] = {}
        self._rate_rows: dict[str, int] = {}

    def update(self, chunk: bids.Recording) -> dict[str, bids.TrackedPoint]:
        """Take the next chunk (the first one must hold the start window); returns its
        tracked points by name."""
        source = self._source = chunk.path or "recording"
        fs = self._fs = chunk.sampling_frequency
        if len(self.points) > 1:
            missing = [p for p in self.points if p not in chunk.points]
            if missing:
                raise ArmtrackError(source, f"tracking needs tracked points "
                                    f"{' and '.join(self.points)}; missing {', '.join(missing)}"
                                    f" (has: {', '.join(sorted(chunk.points)) or 'none'})")
        found = {p: chunk.point(p, "ACCEL", "GYRO") for p in self.points}
        if chunk.timestamps is not None:
            times = chunk.timestamps
            if self._last_time is not None:
                times = np.concatenate([[self._last_time], times])
            steps = np.diff(times)
            steps = steps[np.isfinite(steps)]
            if len(steps) and not np.isclose(np.median(steps), 1.0 / fs, rtol=0.01):
                raise ArmtrackError(source, f"sampling rate {fs:g} Hz disagrees with the time "
                                    f"column (median step {np.median(steps):.6g} s = "
                                    f"{1.0 / np.median(steps):.4g} Hz)")
            if len(chunk.timestamps):
                self._last_time = float(chunk.timestamps[-1])
        first = self.samples == 0
        for name, point in found.items():
            for kind, attr in KINDS:
                data = getattr(point, attr)
                key = (name, kind)
                self._finite[key] = self._finite.get(key, False) or bool(
                    np.isfinite(data).any())
                self._extremes.setdefault(key, _TriadExtremes()).update(data)
            if first:
                self._has_mag[name] = point.mag is not None
                self._start[name] = calibration.start_window(point.gyr, point.acc, fs)
            moving = point.gyr[max(0, self._start[name].samples - self.samples):]
            squared = np.sum(moving**2, axis=1)
            squared = squared[np.isfinite(squared)]
            self._rate_energy[name] = self._rate_energy.get(name, 0.0) + float(squared.sum())
            self._rate_rows[name] = self._rate_rows.get(name, 0) + len(squared)
        self.samples += chunk.n_samples
        return found

    def _rms_rate(self, name: str) -> float:
        """rad/s, the sensor's RMS rate of turn after the static start (0 without rows)."""
        rows = self._rate_rows.get(name, 0)
        return float(np.sqrt(self._rate_energy[name] / rows)) if rows else 0.0

    def _warn_if_swapped(self, source) -> None:
        if not {"upper_arm", "forearm"} <= set(self.points):
            return
        upper, fore = self._rms_rate("upper_arm"), self._rms_rate("forearm")
        if upper > MOVING_RATE and upper > SWAPPED_RATE_RATIO * fore:
            warnings.warn(f"{source}: the upper_arm sensor turned {upper / max(fore, 1e-12):.1f} "
                          "times as fast as the forearm sensor; the forearm turns with the "
                          "upper arm and about the elbow besides, so the two sensors may be "
                          "swapped (the ports' or the channels' order; unless the forearm "
                          "was held still in space while the upper arm moved)",
                          ArmtrackWarning, stacklevel=4)

    def finish(self) -> None:
        """Raise the whole recording's errors and give its warnings."""
        source, fs = self._source, self._fs
        if self.samples / fs < calibration.START_DURATION + 1.0 / fs:
            raise ArmtrackError(source, f"only {self.samples / fs:.2f} s of data; tracking "
                                f"needs at least {calibration.START_DURATION:.0f} s (the static "
                                "start)")
        limit = max(3, SATURATION_FRACTION * self.samples)
        for name in self.points:
            for kind, _ in KINDS:
                if not self._finite[(name, kind)]:
                    raise ArmtrackError(source, f"{name} {kind} has no finite samples")
                ext = self._extremes[(name, kind)]
                flat = ext.highest == ext.lowest
                if flat.all():
                    raise ArmtrackError(source, f"{name} {kind} is constant over the whole "
                                        "recording (sensor stuck or disconnected)")
                if flat.any():
                    warnings.warn(f"{source}: {name} {kind} axis {'xyz'[int(np.argmax(flat))]} "
                                  "is constant over the whole recording (stuck axis?)",
                                  ArmtrackWarning, stacklevel=3)
                for extreme, hits in ((ext.highest, ext.at_highest),
                                      (ext.lowest, ext.at_lowest)):
                    if np.any((hits > limit) & (extreme != 0) & ~flat):
                        warnings.warn(f"{source}: {name} {kind} appears saturated "
                                      f"({int(hits.max())} samples at its extreme value)",
                                      ArmtrackWarning, stacklevel=3)
                        break
            if not self._has_mag[name]:
                warnings.warn(f"{source}: {name} has no magnetometer; using 6D orientation "
                              "(heading from the elbow constraint only)", ArmtrackWarning,
                              stacklevel=3)
            window = self._start[name]
            if not window.still:
                warnings.warn(f"{source}: the first {calibration.START_DURATION:.0f} s of "
                              f"{name} are not static (rate "
                              f"{np.rad2deg(window.gyro_motion):.1f} deg/s RMS); calibration "
                              "is uncertain", ArmtrackWarning, stacklevel=3)
            elif window.x_axis_from_down > HANGING_LIMIT:
                warnings.warn(f"{source}: in the static start the {name} sensor's x axis lies "
                              f"{np.rad2deg(window.x_axis_from_down):.0f} deg from the downward "
                              "vertical; tracking takes each sensor's x axis along its bone, "
                              "pointing to the hand, with the arm hanging: check how the "
                              "sensor is strapped (or which of its axes the device calls x), "
                              "or whether the arm hung", ArmtrackWarning, stacklevel=3)
        self._warn_if_swapped(source)
