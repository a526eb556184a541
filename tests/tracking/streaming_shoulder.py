"""A fixed-lag (streaming) variant of the shoulder smoother, used by the tests to check that
the batch solver's banded system gives the same path when solved window by window."""

from __future__ import annotations

import numpy as np

from armtrack.tracking.shoulder import ShoulderSettings, solve_path


class StreamingShoulder:
    """Fixed-lag version of :func:`estimate_shoulder`: bounded latency for live use.

    Feed chunks of :func:`shoulder_acceleration` output (acceleration, weight, rest);
    each call returns the positions that are now ``lag`` s old.  Every solve covers the
    last ``window`` s, with its first two samples pinned to what was already output
    (position and velocity stay continuous).

    Parameters
    ----------
    fs : float
        Hz.
    start : int
        Samples of the static start (pinned at 0).
    lag : float
        Latency, s.
    window : float
        Length of the sliding least-squares window, s (> lag).
    """

    def __init__(self, fs: float, start: int, lag: float = 1.0, window: float = 8.0,
                 settings: ShoulderSettings | None = None):
        if window <= lag:
            raise ValueError("window must be longer than lag")
        self.fs, self.start = fs, start
        self.lag_samples = max(1, int(round(lag * fs)))
        self.window_samples = max(int(round(window * fs)), self.lag_samples + 3)
        self.settings = settings or ShoulderSettings()
        self._acc = np.zeros((0, 3))
        self._weight = np.zeros(0)
        self._rest = np.zeros(0, dtype=bool)
        self._offset = 0  # absolute index of the buffer's first sample
        self._done = np.zeros((0, 3))  # output positions still inside the buffer
        self._emitted = 0

    def _solve(self, upto: int) -> np.ndarray:
        """Solve over the buffer and return the new positions up to absolute ``upto``."""
        pinned = min(2, len(self._done))
        anchors = self._done[:pinned] if self._emitted else None
        path = solve_path(self._acc, self._weight, self._rest, self.fs,
                          max(0, self.start - self._offset), self.settings,
                          anchor=anchors)
        fresh = path[self._emitted - self._offset:upto - self._offset]
        self._done = np.vstack([self._done, fresh])
        self._emitted = upto
        return fresh

    def update(self, acceleration, weight, rest) -> np.ndarray:
        """Add (M, 3), (M,), (M,) samples; returns the newly final positions (K, 3), m."""
        self._acc = np.vstack([self._acc, acceleration])
        self._weight = np.concatenate([self._weight, weight])
        self._rest = np.concatenate([self._rest, rest])
        ready = self._offset + len(self._acc) - self.lag_samples
        if ready <= self._emitted:
            return np.zeros((0, 3))
        fresh = self._solve(ready)
        drop = max(0, len(self._acc) - self.window_samples)
        drop = min(drop, self._emitted - self._offset - 2)  # keep two output samples
        if drop > 0:
            self._acc, self._weight = self._acc[drop:], self._weight[drop:]
            self._rest, self._done = self._rest[drop:], self._done[drop:]
            self._offset += drop
        return fresh

    def finish(self) -> np.ndarray:
        """Positions of the last ``lag`` s (at the end of a recording)."""
        total = self._offset + len(self._acc)
        if total <= self._emitted:
            return np.zeros((0, 3))
        return self._solve(total)
