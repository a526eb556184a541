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
    # a sample is tainted when any input within one output period of it was missing
    times_in = np.flatnonzero(bad) / fs_in
    times_out = np.arange(len(out)) / fs_out
    if len(times_in):
        nearest = np.searchsorted(times_in, times_out)
        before = np.abs(times_out - times_in[np.clip(nearest - 1, 0, len(times_in) - 1)])
        after = np.abs(times_in[np.clip(nearest, 0, len(times_in) - 1)] - times_out)
        out[np.minimum(before, after) <= 1.0 / fs_out] = np.nan
    return out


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
    t_imu = np.arange(len(imu_signal)) / imu_fs
    ok = np.isfinite(imu_signal)
    if ok.sum() < 10 or np.isfinite(optical_signal).sum() < 10:
        raise ArmtrackError(source, "too few valid samples to synchronise")
    # the IMU signal on the optical grid, over its own span
    grid = np.arange(0, t_imu[-1], 1.0 / optical_fs)
    a = np.interp(grid, t_imu[ok], imu_signal[ok])
    a = a - a.mean()
    steps = int(round(max_lag * optical_fs))
    lags = np.arange(-steps, steps + 1)
    scores = lag_correlations(a, np.asarray(optical_signal, dtype=float), lags)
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
                      "check the synchronisation", ArmtrackWarning, stacklevel=2)
    return Lag(float((lags[best] + shift) / optical_fs), float(scores[best]),
               lags / optical_fs, scores)


def lag_correlations(a: np.ndarray, b: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """Normalised cross-correlation of ``a`` (N,) with ``b`` (M,) shifted by each lag.

    For lag ``L`` (samples), ``a[i]`` pairs with ``b[i + L]`` over their overlap, pairs where
    ``b`` is NaN left out, both sides' means over the kept pairs removed; ``-inf`` where
    the overlap is under half of ``a`` or the kept pairs under 70 % of it (long occlusions,
    no overlap).  ``a`` is finite.  Every lag's sums (pairs, sums and squares of each side,
    products) are cross-correlations, computed at once by FFT
    (``scipy.signal.fftconvolve``): the same scores as a loop over the lags to rounding,
    in a fraction of a second on an hour at 200 Hz.
    """
    from scipy.signal import fftconvolve

    kept = np.isfinite(b)
    b = np.where(kept, b, 0.0)
    kept = kept.astype(float)
    ones = np.ones(len(a))

    lags = np.asarray(lags)
    # lags beyond the ends overlap nowhere (-inf below): their index only clipped
    index = np.clip(lags + len(a) - 1, 0, len(a) + len(b) - 2)

    def paired(x, y):  # sum over i of x[i] y[i + L], for every lag L
        return fftconvolve(y, x[::-1], mode="full")[index]

    pairs = paired(ones, kept)
    sum_a, sum_aa = paired(a, kept), paired(a * a, kept)
    sum_b, sum_bb = paired(ones, b), paired(ones, b * b)
    sum_ab = paired(a, b)
    overlap = np.minimum(len(a), len(b) - lags) - np.maximum(0, -lags)
    count = np.round(pairs)
    scores = np.full(len(lags), -np.inf)
    usable = (overlap >= 0.5 * len(a)) & (count >= 0.7 * len(a)) & (count > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        covariance = sum_ab - sum_a * sum_b / count
        spread = np.sqrt(np.maximum(sum_aa - sum_a**2 / count, 0.0)
                         * np.maximum(sum_bb - sum_b**2 / count, 0.0))
        score = covariance / spread
    usable &= spread > 0
    scores[usable] = score[usable]
    return scores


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
