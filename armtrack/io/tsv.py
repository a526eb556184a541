"""Fast, vectorised writing of numeric tables as tab-separated text.

Python-level number formatting (``%g`` per cell) costs microseconds a cell; an hour of
two-sensor data at 100 Hz is millions of cells.  Here every cell is rounded to a fixed
number of decimals per column and its digits are laid out with numpy, a dozen vectorised
passes over the whole table.  NaN is written as ``n/a`` (the BIDS missing value).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor

import numpy as np

_MAX_DIGITS = 18  # int64 holds 18 decimal digits safely
_PAD = 0
_PARALLEL_CELLS = 2_000_000
_CHUNK_ROWS = 32_768
_AHEAD = 4  # chunks formatted ahead of the writer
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
    return b"".join(iter_table(values, decimals, parallel=parallel))


def iter_table(values: np.ndarray, decimals, *, parallel: bool = True) -> Iterator[bytes]:
    """The text of :func:`format_table`, a block of rows at a time (in order), so that a
    caller can write each block while the next ones are formatted; arguments as there."""
    values = np.asarray(values, dtype=float)
    if values.ndim != 2:
        raise ValueError("format_table needs a 2-D array")
    return iter_side_by_side([values], decimals, parallel=parallel)


def iter_side_by_side(blocks, decimals, *, parallel: bool = True) -> Iterator[bytes]:
    """:func:`iter_table` of blocks of columns side by side, put side by side a chunk of
    rows at a time: the same text, without the whole table in memory.

    Parameters
    ----------
    blocks : sequence of ndarray, shape (N,) or (N, K) each
        Columns, in order.
    decimals, parallel
        As :func:`format_table` (``decimals`` per column of all the blocks).
    """
    blocks = [np.asarray(block, dtype=float) for block in blocks]
    blocks = [block[:, None] if block.ndim == 1 else block for block in blocks]
    if any(block.ndim != 2 or len(block) != len(blocks[0]) for block in blocks):
        raise ValueError("the blocks must be (N,) or (N, K) arrays of the same N rows")
    n_rows, n_cols = len(blocks[0]), sum(block.shape[1] for block in blocks)
    if any(np.isinf(block).any() for block in blocks):
        raise ValueError("cannot write infinite values")
    return _iter_rows(blocks, n_rows, n_cols,
                      np.broadcast_to(np.asarray(decimals, dtype=int), (n_cols,)), parallel)


def _iter_rows(blocks: list, n_rows: int, n_cols: int, decimals: np.ndarray,
               parallel: bool) -> Iterator[bytes]:
    if n_rows == 0 or n_cols == 0:
        return
    parts = [slice(i, i + _CHUNK_ROWS) for i in range(0, n_rows, _CHUNK_ROWS)]
    if not (parallel and len(parts) > 1 and n_rows * n_cols > _PARALLEL_CELLS):
        for part in parts:  # row chunks stay in cache
            yield _format_rows(_side_by_side(blocks, part), decimals)
        return
    # two threads format (numpy frees the GIL) while the caller writes: a few chunks ahead
    # at most, so the text is never all in memory
    with ThreadPoolExecutor(max_workers=2) as pool:
        pending = deque()
        for part in parts:
            pending.append(pool.submit(_format_rows, _side_by_side(blocks, part), decimals))
            if len(pending) > _AHEAD:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()


def _side_by_side(blocks: list, rows: slice) -> np.ndarray:
    """The ``rows`` of the blocks, side by side."""
    return blocks[0][rows] if len(blocks) == 1 else np.hstack([b[rows] for b in blocks])


def _format_rows(values: np.ndarray, decimals: np.ndarray) -> bytes:
    """The text of a block of rows: pad-filled columns side by side, then pads dropped."""
    n_rows, n_cols = values.shape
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
    # uint32 arithmetic where the numbers allow: several times faster than int64 divmod
    rest = numbers.astype(np.uint32) if numbers.max(initial=0) < 2**32 else numbers
    for g in range(groups):
        quotient = rest // 10000
        words[:, groups - 1 - g] = np.take(_LUT_WORDS, rest - quotient * 10000)
        rest = quotient
    return words.view(np.uint8)[:, groups * 4 - width:]


def _format_column(column: np.ndarray, decimals: int) -> np.ndarray:
    """Right-aligned, pad-filled text of one column, shape (N, width) uint8."""
    missing = np.isnan(column)
    has_missing = bool(missing.any())
    scaled = np.round((np.where(missing, 0.0, column) if has_missing else column)
                      * 10.0**decimals)
    magnitude = np.abs(scaled)
    peak = float(magnitude.max(initial=0))
    if peak >= 10.0**_MAX_DIGITS:
        raise ValueError("value too large for its number of decimals")
    negative = scaled < 0
    unit = 10**decimals
    if peak < 2**53:  # exact in float64: split without int64 division
        integer = np.floor(magnitude / unit)
        fraction = magnitude - integer * unit
        low = fraction < 0
        integer[low] -= 1
        fraction[low] += unit
        high = fraction >= unit
        integer[high] += 1
        fraction[high] -= unit
        integer, fraction = integer.astype(np.int64), fraction.astype(np.int64)
    else:
        integer, fraction = np.divmod(magnitude.astype(np.int64), unit)
    int_width = max(1, len(str(int(integer.max(initial=0)))))
    n_int = np.ones(len(column), dtype=np.int64)
    for k in range(1, int_width):
        n_int += integer >= 10**k
    parts = [np.full((len(column), 1), _PAD, dtype=np.uint8), _digits(integer, int_width)]
    if decimals:
        parts += [np.full((len(column), 1), ord("."), dtype=np.uint8),
                  _digits(fraction, decimals)]
    block = np.concatenate(parts, axis=1)
    # leading zeros of the integer part become padding, then the sign goes before the digits
    if int_width > 1:
        leading = np.arange(int_width)[None, :] < (int_width - n_int)[:, None]
        block[:, 1:1 + int_width][leading] = _PAD
    rows = np.flatnonzero(negative)
    block[rows, int_width - n_int[rows]] = ord("-")
    if has_missing:
        block[missing] = _PAD
        if block.shape[1] < 3:
            block = np.concatenate([np.full((len(column), 3 - block.shape[1]), _PAD,
                                            dtype=np.uint8), block], axis=1)
        block[missing, -3:] = np.frombuffer(b"n/a", dtype=np.uint8)
    return block


def write_table(path, values: np.ndarray, decimals, header: list[str] | None = None) -> None:
    """Write a numeric table (optionally with a header line) as TSV to ``path``."""
    _write_text(path, iter_table(values, decimals), header)


def write_side_by_side(path, blocks, columns: list[str]) -> None:
    """:func:`write_array` of blocks of columns ((N,) or (N, K) floats each, the C columns
    named ``columns`` in all), without putting them side by side in memory
    (:func:`iter_side_by_side`)."""
    _write_text(path, iter_side_by_side(blocks, named_decimals(columns)), columns)


def _write_text(path, texts: Iterator[bytes], header: list[str] | None) -> None:
    with open(path, "wb") as handle:
        if header is not None:
            handle.write(("\t".join(header) + "\n").encode())
        for text in texts:
            handle.write(text)


class ArrayWriter:
    """Write a table of named columns a block of rows at a time (bounded memory): the
    same text as :func:`write_array` of all the rows at once.

    Use as a context manager; ``write(values)`` appends (M, C) floats.
    """

    def __init__(self, path, columns: list[str]):
        self.path = path
        self._decimals = named_decimals(columns)
        self._handle = open(path, "wb")
        self._handle.write(("\t".join(columns) + "\n").encode())

    def write(self, values: np.ndarray) -> None:
        for text in iter_table(values, self._decimals):
            self._handle.write(text)

    def close(self) -> None:
        self._handle.close()

    def __enter__(self) -> ArrayWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


#: decimals written per column: positions 1 um, angles 1e-4 deg, time 1 us, counters whole
_INTEGER_COLUMNS = {"interpolated", "packet_counter", "sample_time_fine", "sample_time_coarse",
                    "status_word", "baro_pressure"}
_ANGLE_COLUMNS = {"elbow_flexion", "forearm_rotation", "shoulder_plane_of_elevation",
                  "shoulder_elevation", "shoulder_axial_rotation"}


def named_decimals(columns: list[str]) -> list[int]:
    """Decimals per named column: 1 um for positions, 1e-4 deg for angles, 1 us for time,
    whole counters, 1e-9 for quaternion and matrix elements."""
    out = []
    for name in columns:
        if name in _INTEGER_COLUMNS:
            out.append(0)
        elif name in _ANGLE_COLUMNS or name.startswith("euler_"):
            out.append(4)
        elif name.startswith(("q", "quat_", "mat_", "delta_q_")):
            out.append(9)
        else:  # time (s), positions (m) and sensor values: 6 decimals
            out.append(6)
    return out


def write_array(path, values: np.ndarray, columns: list[str]) -> None:
    """Write (N, C) floats with a header line of the C column names, decimals by name.

    See :func:`named_decimals`; NaN is written as ``n/a``.
    """
    write_table(path, values, named_decimals(columns), header=columns)


def write_frame(path, frame) -> None:
    """Write a numeric DataFrame with its column names as header (see :func:`write_array`)."""
    write_array(path, frame.to_numpy(dtype=float), list(frame.columns))
