"""Fast, vectorised writing of numeric tables as tab-separated text.

Python-level number formatting (``%g`` per cell) costs microseconds a cell; an hour of
two-sensor data at 100 Hz is millions of cells.  Here every cell is rounded to a fixed
number of decimals per column and its digits are laid out with numpy, a dozen vectorised
passes over the whole table.  NaN is written as ``n/a`` (the BIDS missing value).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

_MAX_DIGITS = 18  # int64 holds 18 decimal digits safely
_PAD = 0
_PARALLEL_CELLS = 2_000_000
_POWERS = 10 ** np.arange(1, _MAX_DIGITS, dtype=np.int64)
_LUT_WORDS = np.frombuffer("".join(f"{i:04d}" for i in range(10000)).encode(), dtype=np.uint32)


def column_decimals(values: np.ndarray, significant: int = 10, most: int = 12) -> np.ndarray:
    """Decimals per column that keep ``significant`` digits of the column's largest value."""
    values = np.asarray(values, dtype=float)
    with np.errstate(all="ignore"):
        peak = np.nanmax(np.abs(values), axis=0, initial=0.0) if values.size else np.zeros(
            values.shape[1])
    peak = np.where(np.isfinite(peak) & (peak > 0), peak, 1.0)
    decimals = significant - 1 - np.floor(np.log10(peak)).astype(int)
    return np.clip(decimals, 0, most)


def format_table(values: np.ndarray, decimals, *, parallel: bool = True) -> bytes:
    """Tab-separated text (one line per row, trailing newline) of a 2-D float array.

    Parameters
    ----------
    values : ndarray, shape (N, C)
        Numbers; NaN becomes ``n/a``.  Infinite values are refused.
    decimals : int or sequence of int, length C
        Decimals written per column (rounded half to even).
    parallel : bool
        Format large tables in two threads.

    Returns
    -------
    bytes
        ASCII text.
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 2:
        raise ValueError("format_table needs a 2-D array")
    n_rows, n_cols = values.shape
    if n_rows == 0 or n_cols == 0:
        return b""
    if np.isinf(values).any():
        raise ValueError("cannot write infinite values")
    decimals = np.broadcast_to(np.asarray(decimals, dtype=int), (n_cols,))
    if parallel and n_rows * n_cols > _PARALLEL_CELLS:  # numpy releases the GIL: 2 cores
        with ThreadPoolExecutor(max_workers=2) as pool:
            halves = pool.map(lambda part: format_table(values[part], decimals, parallel=False),
                              (slice(0, n_rows // 2), slice(n_rows // 2, n_rows)))
            return b"".join(halves)
    blocks = []
    for column in range(n_cols):
        blocks.append(_format_column(values[:, column], int(decimals[column])))
        blocks.append(np.full((n_rows, 1), ord("\t" if column < n_cols - 1 else "\n"),
                              dtype=np.uint8))
    table = np.concatenate(blocks, axis=1).reshape(-1)
    return table[table != _PAD].tobytes()


def _digits(numbers: np.ndarray, width: int) -> np.ndarray:
    """Zero-padded decimal digits (N, width) uint8 of non-negative integers, 4 at a time."""
    groups = -(-width // 4)
    words = np.empty((len(numbers), groups), dtype=np.uint32)
    rest = numbers
    for g in range(groups):
        rest, chunk = np.divmod(rest, 10000)
        words[:, groups - 1 - g] = _LUT_WORDS[chunk]
    return words.view(np.uint8)[:, groups * 4 - width:]


def _format_column(column: np.ndarray, decimals: int) -> np.ndarray:
    """Right-aligned, pad-filled text of one column, shape (N, width) uint8."""
    missing = np.isnan(column)
    scaled = np.round(np.where(missing, 0.0, column) * 10.0**decimals)
    if np.abs(scaled).max(initial=0) >= 10.0**_MAX_DIGITS:
        raise ValueError("value too large for its number of decimals")
    ints = scaled.astype(np.int64)
    negative = ints < 0
    integer, fraction = np.divmod(np.abs(ints), 10**decimals)
    n_int = np.searchsorted(_POWERS, integer, side="right") + 1
    int_width = int(n_int.max(initial=1))
    parts = [np.full((len(column), 1), _PAD, dtype=np.uint8), _digits(integer, int_width)]
    if decimals:
        parts += [np.full((len(column), 1), ord("."), dtype=np.uint8),
                  _digits(fraction, decimals)]
    block = np.concatenate(parts, axis=1)
    # leading zeros of the integer part become padding, then the sign goes before the digits
    leading = np.arange(int_width)[None, :] < (int_width - n_int)[:, None]
    block[:, 1:1 + int_width] = np.where(leading, _PAD, block[:, 1:1 + int_width])
    rows = np.flatnonzero(negative)
    block[rows, int_width - n_int[rows]] = ord("-")
    if missing.any():
        block[missing] = _PAD
        if block.shape[1] < 3:
            block = np.concatenate([np.full((len(column), 3 - block.shape[1]), _PAD,
                                            dtype=np.uint8), block], axis=1)
        block[missing, -3:] = np.frombuffer(b"n/a", dtype=np.uint8)
    return block


def write_table(path, values: np.ndarray, decimals, header: list[str] | None = None) -> None:
    """Write a numeric table (optionally with a header line) as TSV to ``path``."""
    with open(path, "wb") as handle:
        if header is not None:
            handle.write(("\t".join(header) + "\n").encode())
        handle.write(format_table(values, decimals))
