"""The rate the shoulder smoother works at: about 50 Hz (37.5-75 Hz), whatever the recording's.

The smoother fits the second difference of the shoulder's path to its acceleration, which
it gets from each sensor's acceleration less the second difference of the sensor's lever
about the shoulder (:func:`armtrack.tracking.shoulder.shoulder_acceleration`).  That second
difference multiplies the orientation's sample-to-sample jitter by ``fs^2``: its noise grows
as ``fs^1.5`` and lies almost all above the shoulder's band (below 3 Hz).  The smoother's
weights are its inverse variance, so at 100 Hz they fall far below what the band's noise
warrants and the excursion prior pulls the path in.  Measured on continuous shrugs with no
other effect (the benchmark's subjects): 0.22-0.29 cm of shoulder error at 100 Hz (seeds
0-2) against 0.07-0.12 cm at 25 Hz (seeds 0-4) and 0.07-0.10 cm at 50 Hz (seeds 0-2);
without sensor noise every rate alike; at 100 Hz with this module 0.07-0.11 cm (seeds 0-4).

So a recording from 1.5 x :data:`SMOOTHER_RATE` (75 Hz) up is taken every ``step`` rows:
orientations as sampled at those rows, rates and specific forces as their centred means
over the step (the motion between the kept rows, not its sample noise), and the path
interpolated back to every row (linearly: between rows at most 1/37.5 s apart that errs by
at most ``a / (8 * 37.5^2)``, 0.09 mm where the shoulder accelerates at 1 m/s^2).  Below
75 Hz (the benchmark's targets are at 25 Hz) nothing changes: the step is 1.

Functions broadcast over (N, D) time series; ``step`` is recording rows per smoother row.
"""

from __future__ import annotations

import numpy as np

#: the smoother's rate, Hz, to within a factor of 1.5 (from 75 Hz up every ``step``-th row is
#: kept)
SMOOTHER_RATE = 50.0


def smoother_step(fs: float) -> int:
    """Recording rows per smoother row at ``fs`` Hz: ``fs / SMOOTHER_RATE`` rounded, at
    least 1 (below 75 Hz: 1; 100 Hz: 2, 120 Hz: 2, 200 Hz: 4), so that the smoother runs
    at 37.5-75 Hz however fast the recording (measured on continuous shrugs alone, seeds
    0-4: 0.09-0.11 cm at 40, 60, 75, 99, 120, 150 and 200 Hz; 0.21 cm at 99 Hz taken
    whole)."""
    return max(1, int(np.floor(fs / SMOOTHER_RATE + 0.5)))


def smoother_rows(n: int, step: int) -> int:
    """Smoother rows of ``n`` recording rows: rows 0, ``step``, 2 ``step``, ... kept."""
    return -(-n // step)


def centred_means(values: np.ndarray, step: int) -> np.ndarray:
    """Means (M, D) of (N, D) rows about every ``step``-th row, M = ``smoother_rows``.

    Each mean is centred on its row: ``step`` rows for an odd step, ``step + 1`` rows with
    the outer two at half weight for an even one (so a rate means the same instant as the
    orientation taken at that row); rows beyond the ends count as the end rows.
    """
    values = np.asarray(values, dtype=float)
    if step == 1:
        return values
    half = step // 2
    weights = np.ones(2 * half + 1)
    if step % 2 == 0:
        weights[0] = weights[-1] = 0.5
    weights /= weights.sum()
    rows = smoother_rows(len(values), step)
    # the end rows repeated beyond the ends, then one strided view per offset (a gather
    # of every kept row's neighbours by index took 30 ms on an hour at 100 Hz)
    padded = np.concatenate([np.repeat(values[:1], half, axis=0), values,
                             np.repeat(values[-1:], half, axis=0)])
    means = np.zeros((rows, values.shape[1]))
    for offset, weight in enumerate(weights):
        means += weight * padded[offset:offset + (rows - 1) * step + 1:step]
    return means


def kept_rows(values: np.ndarray, step: int) -> np.ndarray:
    """Every ``step``-th row (M, D) of (N, D): states such as orientations, as sampled."""
    return np.asarray(values)[::step]


def start_rows(start: int, step: int) -> int:
    """Smoother rows of a static start of ``start`` recording rows (those kept in it)."""
    return smoother_rows(start, step)


def at_recording_rows(values: np.ndarray, step: int, rows: np.ndarray) -> np.ndarray:
    """Smoother rows (M, D) (row ``j`` at recording row ``j step``) at recording ``rows``
    (K,), linearly interpolated, held beyond the last; (K, D).  Boolean columns: the
    value of the kept row at or before each row."""
    values = np.asarray(values)
    position = np.asarray(rows, dtype=float) / step
    if values.dtype == bool:
        return values[np.clip(np.floor(position).astype(int), 0, len(values) - 1)]
    squeeze = values.ndim == 1
    table = values[:, None] if squeeze else values
    below = np.clip(np.floor(position).astype(int), 0, len(table) - 1)
    above = np.minimum(below + 1, len(table) - 1)
    share = np.clip(position - below, 0.0, 1.0)[:, None]
    out = table[below] * (1.0 - share) + table[above] * share
    return out[:, 0] if squeeze else out


def at_recording_rate(values: np.ndarray, step: int, n: int) -> np.ndarray:
    """:func:`at_recording_rows` at every row of an ``n``-row recording."""
    if step == 1:
        return np.asarray(values)
    return at_recording_rows(values, step, np.arange(n))
