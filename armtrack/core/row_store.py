"""Rows of numbers kept in a temporary file: the working memory of long recordings."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np


def row_blocks(n: int, rows: int):
    """Slices covering ``range(n)`` ``rows`` at a time, in order (the last shorter)."""
    return (slice(k, min(k + rows, n)) for k in range(0, n, rows))


class RowStore:
    """Rows of float64 columns in a temporary file, written and read by row range.

    Parameters
    ----------
    columns : int
        Values per row.
    directory : str or Path, optional
        Where the temporary file goes (the system's temporary folder by default).
    path : str or Path, optional
        An existing named file to use instead (:meth:`shared`, :meth:`attach`).
    owner : bool
        With ``path``: remove the file when the store is closed.

    A store made by :meth:`shared` lives in a named file that another process can open
    with :meth:`attach` (:mod:`armtrack.tracking.orientation_worker`); the store that made
    it removes it when closed.
    """

    def __init__(self, columns: int, directory=None, *, path=None, owner: bool = False):
        self.columns = columns
        self.path: Path | None = None if path is None else Path(path)
        self._owner = owner  # removes the named file when closed
        self._file = (tempfile.TemporaryFile(dir=directory) if path is None
                      else open(path, "r+b"))  # closed by close()

    @classmethod
    def shared(cls, columns: int, directory=None) -> RowStore:
        """A store in a named temporary file (:attr:`path`), removed when it is closed."""
        handle, name = tempfile.mkstemp(dir=directory, prefix="armtrack-", suffix=".rows")
        os.close(handle)
        return cls(columns, path=name, owner=True)

    @classmethod
    def attach(cls, path, columns: int) -> RowStore:
        """The store another process made with :meth:`shared` (left in place when closed)."""
        return cls(columns, path=path)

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

    def unshare(self) -> None:
        """No other process needs the file any more: where the system allows, remove its
        name now (the store stays readable here; a run killed later leaves nothing behind).
        On Windows a file open elsewhere keeps its name until it is closed."""
        if not (self._owner and self.path is not None) or os.name == "nt":
            return
        self._file.flush()
        self.path.unlink(missing_ok=True)
        self.path, self._owner = None, False

    def flush(self) -> None:
        """Hand what was written to the operating system (for another process to read)."""
        self._file.flush()

    def close(self) -> None:
        self._file.close()
        if self._owner and self.path is not None:
            self.path.unlink(missing_ok=True)
