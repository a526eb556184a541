"""The shoulder smoother's banded solve, block by block (long recordings in bounded memory).

:func:`armtrack.tracking.shoulder.solve_path` solves the normal equations ``M p = r`` of the
whole recording at once; ``M`` is banded (two off-diagonals).  Split into consecutive blocks
of rows, ``M`` is block tridiagonal, and the coupling of block ``k`` to block ``k + 1`` is a
2 x 2 corner ``E_k`` (rows: the last two of block ``k``; columns: the first two of block
``k + 1``).  Block elimination (the block Thomas algorithm; in filtering terms the
forward pass of an RTS smoother and its backward sweep) then solves it exactly:

* forwards: ``D'_k = D_k - E_{k-1}^T S_{k-1} E_{k-1}`` (a change of its first 2 x 2
  corner) and ``y_k = r_k - E_{k-1}^T t_{k-1}`` (its first two rows), with ``S`` and ``t``
  the last two rows of ``D'^-1`` and ``D'^-1 y`` of the block before; each block keeps
  ``w_k = D'^-1_k y_k`` and ``G_k``, the last two columns of ``D'^-1_k``;
* backwards: ``p_k = w_k - G_k E_k p_{k+1}[:2]``.

One banded factorisation per block, the same arithmetic as the whole solve to rounding.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solveh_banded

from armtrack.core.row_store import RowStore
from armtrack.tracking import shoulder

_PIN = 1e10  # as solve_path pins the static start


@dataclass
class PathBlock:
    """One block's share of the smoother's normal equations.

    Attributes
    ----------
    rows : slice
        Its rows in the recording.
    coupling : ndarray (2, 2)
        ``E``: entries of ``M`` between its last two rows and the next block's first two
        (zero for the last block of a stretch).
    """

    rows: slice
    coupling: np.ndarray


def block_equations(acceleration: np.ndarray, weight: np.ndarray, rest: np.ndarray,
                    fs: float, settings: shoulder.ShoulderSettings, context: slice,
                    rows: slice) -> tuple[np.ndarray, PathBlock]:
    """The normal equations of ``rows`` from a context around them.

    Parameters
    ----------
    acceleration, weight, rest : ndarray (M, 3), (M,), (M,)
        The smoother's inputs over ``context`` (:class:`~armtrack.tracking.shoulder.
        ShoulderAcceleration`).
    fs : float
        Hz.
    settings : ShoulderSettings
    context, rows : slice
        Rows of the recording the inputs cover, and the block's rows inside them (at least
        three rows from either end of the context unless it ends there).

    Returns
    -------
    equations : ndarray (B, 6)
        Per row: the upper banded form of the block's diagonal part (``M[j-2, j]``,
        ``M[j-1, j]``, ``M[j, j]``; entries reaching the block before zeroed) and ``r``.
    block : PathBlock
    """
    bands, rhs = shoulder._normal_equations(acceleration, weight, rest, fs, settings)
    first, last = rows.start - context.start, rows.stop - context.start
    own = bands[:, first:last].copy()
    own[0, :2] = 0.0  # M[j-2, j] of the block's first two rows: the block before
    own[1, 0] = 0.0
    coupling = np.zeros((2, 2))
    if last + 1 < bands.shape[1]:
        coupling = np.array([[bands[0, last], 0.0], [bands[1, last], bands[0, last + 1]]])
    return np.column_stack([own.T, rhs[first:last]]), PathBlock(rows, coupling)


def solve_blocks(blocks: list[PathBlock], equations: RowStore, start: int,
                 settings: shoulder.ShoulderSettings, path: RowStore,
                 directory=None, prior: Callable[[slice], np.ndarray] | None = None) -> None:
    """Solve one stretch's normal equations block by block into ``path`` (3 columns, m).

    ``equations`` holds :func:`block_equations` per row; ``start`` rows from the stretch's
    first are pinned at 0 (the static start; 0 for stretches after a long gap).  The
    excursion prior is added here, so the same equations serve a re-solve: about 0, or
    about ``prior(rows)`` ((B, 3), m: the shoulder rhythm's prediction) when given.
    """
    spread = shoulder.prior_spread(settings, prior is not None)
    kept = RowStore(5, directory)
    try:
        corner = offset = None
        origin = blocks[0].rows.start
        for k, block in enumerate(blocks):
            values = equations.read(block.rows)
            bands = np.ascontiguousarray(values[:, 0:3].T)
            pinned = max(0, min(origin + start, block.rows.stop) - block.rows.start)
            base = np.full(block.rows.stop - block.rows.start, 1.0 / spread**2)
            target = values[:, 3:6].copy()
            if prior is not None:
                target[pinned:] += base[pinned:, None] * prior(block.rows)[pinned:]
            base[:pinned] = _PIN
            bands[2] += base
            if k:
                coupling = blocks[k - 1].coupling
                change = coupling.T @ corner @ coupling
                bands[2, 0] -= change[0, 0]
                bands[2, 1] -= change[1, 1]
                bands[1, 1] -= change[0, 1]
                target[:2] -= coupling.T @ offset
            size = len(target)
            unit = np.zeros((size, 2))
            unit[-2:] = np.eye(2)
            solved = solveh_banded(bands, np.hstack([target, unit]), lower=False)
            corner, offset = solved[-2:, 3:5], solved[-2:, 0:3]
            kept.write(block.rows.start, solved)
        following = None
        for block in reversed(blocks):
            solved = kept.read(block.rows)
            values = solved[:, 0:3]
            if following is not None:
                values = values - solved[:, 3:5] @ (block.coupling @ following)
            path.write(block.rows.start, values)
            following = values[:2]
    finally:
        kept.close()
