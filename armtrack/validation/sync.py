"""Putting the optical reference and the IMU track on one clock and in one frame.

- Rate: anti-aliased polyphase resampling (``scipy.signal.resample_poly``) of each marker;
  a resampled sample whose filter support touches an occlusion gap is NaN (gaps are
  excluded, never interpolated silently).
- Clock: the lag maximising the normalised cross-correlation of a frame-invariant signal
  (elbow flexion, or the wrist's distance from the shoulder) between the two systems,
  searched at the optical rate with a parabolic refinement.
- Frame: the least-squares rigid transform (Kabsch/Horn) between corresponding joint
  positions, the paper's "direct 3-D coordinate transformation".
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.core.geometry import rigid_transform
from armtrack.core.row_store import row_blocks


def resample_with_gaps(x: np.ndarray, fs_in: float, fs_out: float) -> np.ndarray:
    """Resample (N, D) from ``fs_in`` to ``fs_out`` Hz; NaN where a gap was near.

    Row ``k`` of the result is at ``k / fs_out`` s.
    """
    from scipy import signal

    x = np.asarray(x, dtype=float)
    bad = ~np.all(np.isfinite(x), axis=1)
    t = np.arange(len(x))
    filled = x.copy()
    if bad.all():
        return np.full((int(len(x) * fs_out / fs_in), x.shape[1]), np.nan)
    for d in range(x.shape[1]):
        filled[bad, d] = np.interp(t[bad], t[~bad], x[~bad, d])
    ratio = Fraction(fs_out / fs_in).limit_denominator(1000)
    out = signal.resample_poly(filled, ratio.numerator, ratio.denominator, axis=0,
                               padtype="line")
    out[_near_missing(np.flatnonzero(bad) / fs_in, np.arange(len(out)) / fs_out,
                      1.0 / fs_out)] = np.nan
    return out


def _near_missing(missing_s: np.ndarray, times_s: np.ndarray, period: float) -> np.ndarray:
    """Which output times (M,) s lie within ``period`` s of a missing input's time (sorted,
    (K,) s): those resampled samples are tainted and left out."""
    if not len(missing_s):
        return np.zeros(len(times_s), dtype=bool)
    nearest = np.searchsorted(missing_s, times_s)
    before = np.abs(times_s - missing_s[np.clip(nearest - 1, 0, len(missing_s) - 1)])
    after = np.abs(missing_s[np.clip(nearest, 0, len(missing_s) - 1)] - times_s)
    return np.minimum(before, after) <= period


@dataclass
class Lag:
    """Clock offset between the systems.

    Attributes
    ----------
    seconds : float
        Optical time of the IMU's time zero: IMU time ``t`` is optical time ``t + seconds``.
    correlation : float
        Peak normalised cross-correlation.
    candidates_s, scores : ndarray (K,)
        The lags tried (s) and their normalised cross-correlation (-inf where the two
        did not overlap enough to compare).
    """

    seconds: float
    correlation: float
    candidates_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    scores: np.ndarray = field(default_factory=lambda: np.zeros(0))


def estimate_lag(imu_signal: np.ndarray, imu_fs: float, optical_signal: np.ndarray,
                 optical_fs: float, max_lag: float = 3.0, source: str = "reference") -> Lag:
    """Lag of the optical clock against the IMU clock from two versions of one signal.

    Parameters
    ----------
    imu_signal : ndarray (N,)
        At ``imu_fs``.
    optical_signal : ndarray (M,)
        The same quantity from the optical system, at ``optical_fs``.
    max_lag : float
        Search window, s (+-).

    Raises
    ------
    ArmtrackError
        When the best lag lies at the edge of the window (the true one may be outside).
    """
    imu_signal = np.asarray(imu_signal, dtype=float)
    optical_signal = np.asarray(optical_signal, dtype=float)
    return estimate_lag_in_blocks(lambda rows: imu_signal[rows], len(imu_signal), imu_fs,
                                  lambda rows: optical_signal[rows], len(optical_signal),
                                  optical_fs, max_lag, source)


def estimate_lag_in_blocks(read_imu, n_imu: int, imu_fs: float, read_optical, n_optical: int,
                           optical_fs: float, max_lag: float = 3.0,
                           source: str = "reference") -> Lag:
    """:func:`estimate_lag` of signals too long to hold: ``read_imu(slice)`` and
    ``read_optical(slice)`` give those samples of each (1-D), read :data:`LAG_BLOCK` at a
    time; only the IMU signal's finite mask (N,) is held."""
    ok = np.zeros(n_imu, dtype=bool)
    for rows in row_blocks(n_imu, LAG_BLOCK):
        ok[rows] = np.isfinite(read_imu(rows))
    optical_finite = sum(int(np.isfinite(read_optical(rows)).sum())
                         for rows in row_blocks(n_optical, LAG_BLOCK))
    if ok.sum() < 10 or optical_finite < 10:
        raise ArmtrackError(source, "too few valid samples to synchronise")
    # the IMU signal on the optical grid (np.arange(0, t_last, 1 / optical_fs)), its mean
    # removed: a block of it at a time
    step = 1.0 / optical_fs
    grid_length = int(np.ceil(((n_imu - 1) / imu_fs) / step))

    def on_grid(first: int, stop: int) -> np.ndarray:
        times = np.arange(first, stop) * step
        low = max(0, int(np.floor(times[0] * imu_fs)) - 1)
        high = min(n_imu - 1, int(np.ceil(times[-1] * imu_fs)) + 1)
        before = _nearest_valid(ok, low, -1)
        after = _nearest_valid(ok, high, 1)
        low = before if before is not None else low
        high = after if after is not None else high
        index = np.flatnonzero(ok[low:high + 1]) + low
        if not len(index):  # no finite sample here: the nearest ones, wherever they lie
            index = np.array([i for i in (before, after) if i is not None])
        return np.interp(times, index / imu_fs, read_imu(slice(index[0], index[-1] + 1))[
            index - index[0]])

    mean = sum(float(on_grid(rows.start, rows.stop).sum())
               for rows in row_blocks(grid_length, LAG_BLOCK)) / grid_length
    steps = int(round(max_lag * optical_fs))
    lags = np.arange(-steps, steps + 1)
    scores = _lag_scores(lambda first, stop: on_grid(first, stop) - mean, grid_length,
                         lambda begin, end: np.asarray(read_optical(slice(begin, end)),
                                                       dtype=float), n_optical, lags)
    if not np.isfinite(scores).any():
        raise ArmtrackError(source, "no overlap between the IMU and optical recordings")
    best = int(np.argmax(scores))
    if best in (0, len(lags) - 1) or not np.isfinite(scores[best - 1]) or \
            not np.isfinite(scores[best + 1]):
        raise ArmtrackError(source, f"clock offset at the edge of the +-{max_lag:g} s search "
                            f"window ({lags[best] / optical_fs:+.3f} s); the recordings may "
                            "not overlap")
    y0, y1, y2 = scores[best - 1], scores[best], scores[best + 1]
    shift = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) if (y0 - 2 * y1 + y2) != 0 else 0.0
    if scores[best] < 0.8:
        warnings.warn(f"{source}: weak correlation between the systems ({scores[best]:.2f}); "
                      "check the synchronisation", ArmtrackWarning, stacklevel=3)
    return Lag(float((lags[best] + shift) / optical_fs), float(scores[best]),
               lags / optical_fs, scores)


def lag_correlations(a: np.ndarray, b: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """Normalised cross-correlation of ``a`` (N,) with ``b`` (M,) shifted by each lag.

    For lag ``L`` (samples), ``a[i]`` pairs with ``b[i + L]`` over their overlap, pairs where
    ``b`` is NaN left out, both sides' means over the kept pairs removed; ``-inf`` where
    the overlap is under half of ``a`` or the kept pairs under 70 % of it (long occlusions,
    no overlap).  ``a`` is finite.  Every lag's sums (pairs, sums and squares of each side,
    products) are cross-correlations, computed by FFT (``scipy.signal.fftconvolve``)
    :data:`LAG_BLOCK` samples of ``a`` at a time (the temporaries stay small however long
    the recording): the same scores as a loop over the lags to rounding, in a fraction of
    a second on an hour at 200 Hz.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return _lag_scores(lambda first, stop: a[first:stop], len(a),
                       lambda begin, end: b[begin:end], len(b), np.asarray(lags))


def _lag_scores(a_block, len_a: int, b_part, len_b: int, lags: np.ndarray) -> np.ndarray:
    """:func:`lag_correlations` of ``a`` and ``b`` given by ``a_block(first, stop)`` and
    ``b_part(begin, end)``."""
    pairs, sum_a, sum_aa, sum_b, sum_bb, sum_ab = _lag_sums(a_block, len_a, b_part, len_b,
                                                            lags)
    overlap = np.minimum(len_a, len_b - lags) - np.maximum(0, -lags)
    count = np.round(pairs)
    scores = np.full(len(lags), -np.inf)
    usable = (overlap >= 0.5 * len_a) & (count >= 0.7 * len_a) & (count > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        covariance = sum_ab - sum_a * sum_b / count
        spread = np.sqrt(np.maximum(sum_aa - sum_a**2 / count, 0.0)
                         * np.maximum(sum_bb - sum_b**2 / count, 0.0))
        score = covariance / spread
    usable &= spread > 0
    scores[usable] = score[usable]
    return scores


#: samples of the first signal whose products with the second are summed by one FFT
LAG_BLOCK = 1 << 18


def _lag_sums(a_block, len_a: int, b_part, len_b: int, lags: np.ndarray) -> tuple:
    """For each lag L (K,): the pairs of ``a[i]`` with a finite ``b[i + L]``, and the sums
    over them of a, a^2, b, b^2 and ab; :data:`LAG_BLOCK` samples of ``a`` at a time (each
    block's products with the part of ``b`` it meets: one FFT per sum)."""
    from scipy.signal import fftconvolve

    low, high = int(lags.min()), int(lags.max())
    totals = np.zeros((6, len(lags)))
    for first in range(0, len_a, LAG_BLOCK):
        block = a_block(first, min(first + LAG_BLOCK, len_a))
        # the part of b these samples meet at any lag
        begin, end = max(0, first + low), min(len_b, first + len(block) + high)
        if end <= begin:
            continue
        part = b_part(begin, end)
        kept = np.isfinite(part)
        part = np.where(kept, part, 0.0)
        kept = kept.astype(float)
        ones = np.ones(len(block))
        index = lags + first - begin + len(block) - 1
        inside = (index >= 0) & (index < len(part) + len(block) - 1)
        for k, (x, y) in enumerate(((ones, kept), (block, kept), (block * block, kept),
                                    (ones, part), (ones, part * part), (block, part))):
            # sum over i of x[i] y[i + L]
            full = fftconvolve(y, x[::-1], mode="full")
            totals[k, inside] += full[index[inside]]
    return tuple(totals)


def on_imu_clock(positions: np.ndarray, optical_fs: float, lag: float, imu_fs: float,
                 n_imu: int) -> np.ndarray:
    """Optical positions (M, 3) at the IMU sample times (n_imu, 3), NaN outside or in gaps.

    Shifted by the lag to the nearest optical frame (half an optical frame at most), then
    resampled with :func:`resample_with_gaps`.
    """
    shift = int(round(lag * optical_fs))
    out = np.full((n_imu, positions.shape[1]), np.nan)
    if shift >= 0:
        part = positions[shift:]
        offset = 0
    else:
        part = positions
        offset = int(round(-shift * imu_fs / optical_fs))
    resampled = resample_with_gaps(part, optical_fs, imu_fs)
    count = min(n_imu - offset, len(resampled))
    if count > 0:
        out[offset:offset + count] = resampled[:count]
    return out


def align(estimate: dict[str, np.ndarray], reference: dict[str, np.ndarray],
          rows: np.ndarray | None = None):
    """Rigid transform taking the reference joints into the IMU frame, fitted on all joints.

    Parameters
    ----------
    estimate, reference : dict of str to ndarray (N, 3)
        Joint positions of the two systems on one clock.
    rows : ndarray (N,) bool, optional
        Rows used for the fit (all by default; NaN rows are skipped anyway).

    Returns
    -------
    rotation (3, 3), translation (3,), dict
        ``imu_from_reference`` and the reference joints moved into the IMU frame.
    """
    names = [n for n in estimate if n in reference]
    rows = slice(None) if rows is None else rows
    est = np.vstack([estimate[n][rows] for n in names])
    ref = np.vstack([reference[n][rows] for n in names])
    rotation, translation = rigid_transform(ref, est)
    moved = {n: reference[n] @ rotation.T + translation for n in reference}
    return rotation, translation, moved


def _nearest_valid(valid: np.ndarray, index: int, step: int) -> int | None:
    """The first index from ``index`` on (``step`` 1) or back (-1) where ``valid`` holds,
    looked for a growing stretch at a time (a gap is short next to a recording)."""
    size = 1024
    while True:
        if step > 0:
            if index >= len(valid):
                return None
            part = valid[index:index + size]
            if part.any():
                return index + int(np.argmax(part))
            index += size
        else:
            if index < 0:
                return None
            part = valid[max(0, index - size + 1):index + 1]
            if part.any():
                return index - int(np.argmax(part[::-1]))
            index -= size
        size *= 2


def on_imu_clock_in_windows(read, valid: np.ndarray, optical_fs: float, lag: float,
                            imu_fs: float, n_imu: int, rows: int):
    """:func:`on_imu_clock` of a recording too long to hold, ``rows`` IMU samples at a time.

    Parameters
    ----------
    read : callable
        ``read(slice)`` gives those optical frames' values (M, D).
    valid : ndarray (n_frames,) bool
        Frames whose D values are all finite.
    optical_fs, lag, imu_fs, n_imu
        As :func:`on_imu_clock`.
    rows : int
        IMU samples per window.

    Yields
    ------
    slice, ndarray (m, D)
        IMU rows and their values: the rows :func:`on_imu_clock` gives of the whole, to
        rounding.  Each window reads the frames its filter reaches; a gap is filled from the
        valid frames on either side of it, wherever they are, and the ends are extended
        along the line through the first and last (filled) frames, as
        :func:`resample_with_gaps` does on the whole.
    """
    from scipy import signal

    shift = int(round(lag * optical_fs))
    first_frame = max(shift, 0)
    offset = 0 if shift >= 0 else int(round(-shift * imu_fs / optical_fs))
    frames = len(valid) - first_frame  # the part resampled
    part_valid = valid[first_frame:]
    ratio = Fraction(imu_fs / optical_fs).limit_denominator(1000)
    up, down = ratio.numerator, ratio.denominator
    count = max(0, min(n_imu - offset, -(-frames * up // down))) if frames > 0 else 0
    if count == 0 or not part_valid.any():  # nothing overlaps: NaN throughout
        width = read(slice(0, 1)).shape[1]
        for rows_out in row_blocks(n_imu, rows):
            yield rows_out, np.full((rows_out.stop - rows_out.start, width), np.nan)
        return
    first_valid = int(np.argmax(part_valid))
    last_valid = frames - 1 - int(np.argmax(part_valid[::-1]))
    first_value = read(slice(first_frame + first_valid, first_frame + first_valid + 1))[0]
    last_value = read(slice(first_frame + last_valid, first_frame + last_valid + 1))[0]
    slope = (last_value - first_value) / max(frames - 1, 1)
    reach = 10 * max(up, down) // up + 2 * down + 2  # input frames the filter reaches
    extension = (reach // down + 1) * down
    for rows_out in row_blocks(n_imu, rows):
        lo, hi = max(rows_out.start, offset), min(rows_out.stop, offset + count)
        block = np.full((rows_out.stop - rows_out.start, len(first_value)), np.nan)
        if hi > lo:
            k0, k1 = lo - offset, hi - offset  # outputs of the resampled part
            start = max(0, (k0 * down) // up - reach) // down * down
            stop = min(frames, -(-(k1 * down) // up) + reach)
            x = np.array(read(slice(first_frame + start, first_frame + stop)), dtype=float)
            _fill_gaps(x, part_valid, start, read, first_frame)
            before = first_value + slope * np.arange(-extension, 0)[:, None] \
                if start == 0 else x[:0]
            after = last_value + slope * np.arange(1, extension + 1)[:, None] \
                if stop == frames else x[:0]
            y = signal.resample_poly(np.vstack([before, x, after]), up, down, axis=0,
                                     padtype="line")
            base = (start - len(before)) * up // down
            values = y[k0 - base:k1 - base]
            bad = np.flatnonzero(~part_valid[start:stop]) + start
            values[_near_missing(bad / optical_fs, np.arange(k0, k1) / imu_fs,
                                 1.0 / imu_fs)] = np.nan
            block[lo - rows_out.start:hi - rows_out.start] = values
        yield rows_out, block


def _fill_gaps(x: np.ndarray, valid: np.ndarray, start: int, read, first_frame: int) -> None:
    """Fill the missing frames of ``x`` (frames ``start`` on of the part) in place by
    linear interpolation between the valid frames around each gap, as
    :func:`resample_with_gaps` fills them on the whole (held beyond the first and last)."""
    stop = start + len(x)
    bad = ~valid[start:stop]
    if not bad.any():
        return
    t = np.arange(start, stop)
    known_t, known = [t[~bad]], [x[~bad]]
    for index, step in ((start - 1, -1), (stop, 1)):  # the gaps' far ends
        if (step < 0 and bad[0]) or (step > 0 and bad[-1]):
            found = _nearest_valid(valid, index, step)
            if found is not None:
                known_t.append(np.array([found]))
                known.append(read(slice(first_frame + found, first_frame + found + 1)))
    order = np.argsort(np.concatenate(known_t), kind="stable")
    known_t = np.concatenate(known_t)[order]
    known = np.vstack(known)[order]
    for d in range(x.shape[1]):
        x[bad, d] = np.interp(t[bad], known_t, known[:, d])
