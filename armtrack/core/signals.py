"""Signal conditioning: the paper's filters, resampling and gap handling.

Filters are Butterworth in second-order sections.  Offline (``causal=False``) they run
forwards and backwards (zero phase, the squared magnitude response); streaming
(``causal=True``) they run forwards only, with the phase lag that implies.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from armtrack.core.errors import ArmtrackWarning

#: the paper's choices (section 2.2): accelerometer low-pass 10 Hz, gyroscope high-pass 0.05 Hz
PAPER_ACC_LOWPASS_HZ = 10.0
PAPER_GYR_HIGHPASS_HZ = 0.05
FILTER_ORDER = 2


def _signal():
    # scipy.signal takes ~0.7 s to import; only the paper's pipeline and resampling need it
    from scipy import signal

    return signal


def _sos(kind: str, cutoff: float, fs: float, order: int):
    return _signal().butter(order, cutoff, btype=kind, fs=fs, output="sos")


def lowpass(x: np.ndarray, fs: float, cutoff: float = PAPER_ACC_LOWPASS_HZ, *,
            order: int = FILTER_ORDER, causal: bool = False) -> np.ndarray:
    """Butterworth low-pass along axis 0.

    Parameters
    ----------
    x : ndarray, shape (N, ...)
        Signal sampled at ``fs`` Hz.
    fs, cutoff : float
        Hz.  A cutoff at or above Nyquist returns ``x`` unchanged (nothing to remove).
    order : int
        Filter order (per pass).
    causal : bool
        Forward only (streaming) instead of zero-phase forward-backward.

    Returns
    -------
    ndarray, same shape as ``x``
    """
    x = np.asarray(x, dtype=float)
    if cutoff >= 0.5 * fs:
        return x.copy()
    sos = _sos("lowpass", cutoff, fs, order)
    signal = _signal()
    if causal:
        zi = signal.sosfilt_zi(sos)[:, :, None] * x[:1].reshape(1, 1, -1)
        return signal.sosfilt(sos, x.reshape(len(x), -1), axis=0,
                              zi=zi)[0].reshape(x.shape)
    return signal.sosfiltfilt(sos, x, axis=0)


def highpass(x: np.ndarray, fs: float, cutoff: float = PAPER_GYR_HIGHPASS_HZ, *,
             order: int = FILTER_ORDER, causal: bool = False) -> np.ndarray:
    """Butterworth high-pass along axis 0 (see :func:`lowpass` for the parameters)."""
    x = np.asarray(x, dtype=float)
    sos = _sos("highpass", cutoff, fs, order)
    signal = _signal()
    if causal:
        return signal.sosfilt(sos, x, axis=0)
    # long padding: a 0.05 Hz filter rings for tens of seconds
    return signal.sosfiltfilt(sos, x, axis=0, padtype="even",
                              padlen=min(len(x) - 1, int(3 * fs / cutoff)))


def resample(x: np.ndarray, fs_in: float, fs_out: float) -> np.ndarray:
    """Anti-aliased polyphase resampling along axis 0 (``scipy.signal.resample_poly``).

    Parameters
    ----------
    x : ndarray (N, ...)
        Signal at ``fs_in`` Hz without NaN.
    fs_in, fs_out : float
        Hz; their ratio is approximated by a fraction with denominator <= 1000.

    Returns
    -------
    ndarray (M, ...)
        Row ``k`` is the value at ``k / fs_out`` s.
    """
    ratio = Fraction(fs_out / fs_in).limit_denominator(1000)
    return _signal().resample_poly(np.asarray(x, dtype=float), ratio.numerator,
                                ratio.denominator, axis=0, padtype="line")


@dataclass
class GapReport:
    """NaN runs found in a recording.

    Attributes
    ----------
    filled : ndarray of bool, shape (N,)
        Rows that were NaN and have been interpolated.
    segments : list of slice
        Contiguous stretches without long gaps (one slice when there are none).
    long_gaps : list of tuple of float
        ``(start, stop)`` times, s, of gaps too long to interpolate.
    """

    filled: np.ndarray
    segments: list
    long_gaps: list


def nan_runs(bad: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` index pairs (stop exclusive) of the True runs in a boolean array."""
    edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def gap_report(missing: np.ndarray, fs: float, max_gap: float = 0.2) -> GapReport:
    """Which missing rows :func:`fill_gaps` interpolates and which gaps split the recording.

    Parameters
    ----------
    missing : ndarray of bool, shape (N,)
        Rows with a missing value.
    fs : float
        Hz.
    max_gap : float
        Longest run interpolated, s; longer runs and runs at either end are long gaps.
    """
    n = len(missing)
    filled = np.zeros(n, dtype=bool)
    long_gaps, cuts = [], []
    for start, stop in nan_runs(missing):
        if (stop - start) / fs <= max_gap and start != 0 and stop != n:
            filled[start:stop] = True
        else:
            long_gaps.append((start / fs, stop / fs))
            cuts.append((start, stop))
    segments, begin = [], 0
    for start, stop in cuts:
        if start > begin:
            segments.append(slice(begin, start))
        begin = stop
    if begin < n:
        segments.append(slice(begin, n))
    return GapReport(filled=filled, segments=segments, long_gaps=long_gaps)


def fill_gaps(x: np.ndarray, fs: float, max_gap: float = 0.2, *,
              source: str = "signal", warn: bool = True) -> tuple[np.ndarray, GapReport]:
    """Interpolate short NaN runs; report long ones (which split the recording).

    Parameters
    ----------
    x : ndarray, shape (N, D)
        Signal; a row counts as missing when any of its values is NaN.
    fs : float
        Hz.
    max_gap : float
        Longest run interpolated (linearly), s.
    source : str
        Named in warnings.
    warn : bool
        Warn when samples were interpolated.

    Returns
    -------
    filled : ndarray (N, D)
        Copy of ``x`` with short gaps interpolated (long gaps left NaN).
    report : GapReport
    """
    (filled,), report = fill_gaps_of([x], fs, max_gap, source=source, warn=warn)
    # fill_gaps_of copies only what it fills
    return (filled.copy() if np.may_share_memory(filled, x) else filled), report


def fill_gaps_of(parts: list[np.ndarray], fs: float, max_gap: float = 0.2, *,
                 source: str = "signal", warn: bool = True
                 ) -> tuple[list[np.ndarray], GapReport]:
    """:func:`fill_gaps` of arrays side by side, without putting them side by side.

    Parameters
    ----------
    parts : list of ndarray, shape (N, D_k) each
        Signals of the same rows; a row counts as missing when any of them has a NaN there.
    fs, max_gap, source, warn
        As :func:`fill_gaps`.

    Returns
    -------
    filled : list of ndarray, shape (N, D_k) each
        Each part with short gaps interpolated from the rows where every part is finite (as
        :func:`fill_gaps` of the parts side by side, to the bit), float64 in C order: a
        copy where it had a gap, else the part itself where it is in that order already.
    report : GapReport
    """
    finite = np.ones(len(parts[0]), dtype=bool)
    for part in parts:  # column by column: a row-wise all() is slow on C-ordered (N, 3)
        for d in range(part.shape[1]):
            finite &= np.isfinite(part[:, d])
    parts = [np.ascontiguousarray(part, dtype=float) for part in parts]
    report = gap_report(~finite, fs, max_gap)
    if not report.filled.any():
        return parts, report
    good = np.flatnonzero(finite)
    rows = np.flatnonzero(report.filled)
    filled = []
    for part in parts:
        part = part.copy()
        for d in range(part.shape[1]):
            part[rows, d] = np.interp(rows, good, part[good, d])
        filled.append(part)
    if warn:
        warn_interpolated(report.filled, source)
    return filled, report


def warn_interpolated(filled: np.ndarray, source: str) -> None:
    """Say how many samples (``filled``, (N,) bool) were interpolated, in how many gaps."""
    if filled.any():
        warnings.warn(f"{source}: interpolated {filled.sum()} missing samples in "
                      f"{len(nan_runs(filled))} short gap(s)", ArmtrackWarning, stacklevel=3)
