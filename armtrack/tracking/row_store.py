"""Rows of numbers kept in a temporary file: the working memory of long recordings."""

from __future__ import annotations

import tempfile

import numpy as np


class RowStore:
    """Rows of float64 columns in a temporary file, written and read by row range.

    Parameters
    ----------
    columns : int
        Values per row.
    directory : str or Path, optional
        Where the temporary file goes (the system's temporary folder by default).
    """

    def __init__(self, columns: int, directory=None):
        self.columns = columns
        self._file = tempfile.TemporaryFile(dir=directory)

    def write(self, first: int, values: np.ndarray) -> None:
        """Put ``values`` (M, columns) at rows ``first`` to ``first + M``."""
        values = np.ascontiguousarray(values, dtype=np.float64)
        self._file.seek(first * self.columns * 8)
        self._file.write(memoryview(values).cast("B"))

    def read(self, rows: slice) -> np.ndarray:
        """Rows ``rows.start`` to ``rows.stop`` as a (M, columns) array."""
        self._file.seek(rows.start * self.columns * 8)
        count = (rows.stop - rows.start) * self.columns
        data = np.empty((rows.stop - rows.start, self.columns))
        got = self._file.readinto(memoryview(data).cast("B"))
        if got != count * 8:
            raise ValueError(f"rows {rows.start}-{rows.stop} were never written")
        return data

    def close(self) -> None:
        self._file.close()
