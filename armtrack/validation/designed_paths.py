"""The "designed paths" experiment (paper Table 1): the mean wrist cycle against a template.

From a session of tracing a printed circle (radius 0.10 m) or rectangle (0.20 x 0.14 m):

1. the drawing plane is the least-variance plane of the wrist path in the middle of the
   session; the longest stretch within 1 cm of it is the drawing;
2. the path is cut into cycles by its phase angle about the centroid in that plane, each
   cycle resampled at fixed phases, and the cycles averaged (the mean cycle);
3. the template is fitted to the mean cycle by an in-plane rotation and translation
   (iterated closest points with a 2-D Kabsch step; the size is not fitted);
4. the errors (mean cycle minus closest template point) give the paper's statistics per axis:
   in-plane x, in-plane y, and z out of the plane (template z = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armtrack.core.errors import ArmtrackError
from armtrack.core.geometry import rigid_transform
from armtrack.validation import stats

CIRCLE_RADIUS = 0.10
RECTANGLE_SIZE = (0.20, 0.14)
PHASES = 360
PLANE_TOLERANCE = 0.01  # m: samples farther from the drawing plane are not on the paper


def _runs(flags: np.ndarray):
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True)


def template(shape: str, points: int = 4000) -> np.ndarray:
    """Dense template outline (points, 2), m, centred on the origin."""
    if shape == "circle":
        angle = np.linspace(0, 2 * np.pi, points, endpoint=False)
        return CIRCLE_RADIUS * np.column_stack([np.cos(angle), np.sin(angle)])
    if shape == "rectangle":
        w, h = RECTANGLE_SIZE
        corners = np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2],
                            [-w / 2, -h / 2]])
        lengths = np.linalg.norm(np.diff(corners, axis=0), axis=1)
        s = np.linspace(0, lengths.sum(), points, endpoint=False)
        edges = np.concatenate([[0], np.cumsum(lengths)])
        return np.column_stack([np.interp(s, edges, corners[:, k]) for k in range(2)])
    raise ArmtrackError(None, f"unknown designed path {shape!r} (circle or rectangle)")


@dataclass
class DesignedPathResult:
    """Outcome of :func:`analyse`.

    Attributes
    ----------
    shape : str
    cycles : int
        Complete cycles averaged.
    mean_cycle : ndarray (PHASES, 3)
        In-plane x, y and out-of-plane z, m, after the template fit.
    matched : ndarray (PHASES, 3)
        Closest template points (z = 0).
    table : dict
        Mean, S.D., RMS, Correlation, p-Value (averaged over axes; correlation over the two
        in-plane axes, the template has no z variation).
    per_axis : DataFrame
    """

    shape: str
    cycles: int
    mean_cycle: np.ndarray
    matched: np.ndarray
    table: dict
    per_axis: object


def _plane(path: np.ndarray):
    centre = path.mean(axis=0)
    _, _, vt = np.linalg.svd(path - centre, full_matrices=False)
    return centre, vt  # rows: in-plane u, in-plane v, normal


def _moving(path: np.ndarray, fs: float, speed: float = 0.02) -> np.ndarray:
    velocity = np.gradient(path, 1.0 / fs, axis=0)
    return np.linalg.norm(velocity, axis=1) > speed


def _fit_template(points: np.ndarray, outline: np.ndarray, iterations: int = 50):
    """2-D rotation and translation moving ``points`` onto the ``outline`` (ICP)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(outline)
    rotation, shift = np.eye(2), -points.mean(axis=0)
    for _ in range(iterations):
        moved = points @ rotation.T + shift
        _, index = tree.query(moved)
        target = outline[index]
        new_rotation, new_shift = rigid_transform(points, target)
        done = np.allclose(new_rotation, rotation) and np.allclose(new_shift, shift)
        rotation, shift = new_rotation, new_shift
        if done:
            break
    moved = points @ rotation.T + shift
    _, index = tree.query(moved)
    return moved, outline[index]


def analyse(wrist: np.ndarray, fs: float, shape: str, *, source: str = "path") -> \
        DesignedPathResult:
    """Mean-cycle analysis of a designed-path session (see the module docstring).

    Parameters
    ----------
    wrist : ndarray (N, 3)
        Wrist positions, m (any frame).
    fs : float
        Hz.
    shape : {"circle", "rectangle"}
    """
    outline = template(shape)
    ok = np.all(np.isfinite(wrist), axis=1)
    moving = ok & _moving(np.where(ok[:, None], wrist, 0.0), fs)
    if moving.sum() < 2 * fs:
        raise ArmtrackError(source, "the wrist hardly moves: not a designed-path session")
    index = np.flatnonzero(moving)
    middle = index[len(index) // 4: 3 * len(index) // 4]  # surely drawing, not reaching to it
    centre, axes = _plane(wrist[middle])
    local_all = (np.where(ok[:, None], wrist, np.nan) - centre) @ axes.T  # u, v, w
    on_paper = ok & (np.abs(local_all[:, 2]) < PLANE_TOLERANCE)
    runs = [(a, b) for a, b in _runs(on_paper)]
    if not runs or max(b - a for a, b in runs) < 2 * fs:
        raise ArmtrackError(source, f"the wrist path does not stay within "
                            f"{100 * PLANE_TOLERANCE:.0f} cm of a drawing plane")
    start, stop = max(runs, key=lambda r: r[1] - r[0])
    local = local_all[start:stop]
    phase = np.unwrap(np.arctan2(local[:, 1], local[:, 0]))
    if phase[-1] < phase[0]:  # traced clockwise: mirror v so the phase increases
        local[:, 1] *= -1
        phase = -phase
    phase -= phase[0]
    turns = int(np.floor(phase[-1] / (2 * np.pi)))
    if turns < 2:
        raise ArmtrackError(source, f"only {turns} complete cycle(s) of the {shape}; need 2")
    grid = np.arange(PHASES) / PHASES * 2 * np.pi
    order = np.maximum.accumulate(phase)  # monotonic for interpolation (pauses at corners)
    cycles = np.stack([np.column_stack([np.interp(k * 2 * np.pi + grid, order, local[:, d])
                                        for d in range(3)]) for k in range(turns)])
    mean_cycle = cycles.mean(axis=0)
    moved, matched_2d = _fit_template(mean_cycle[:, :2], outline)
    estimate = np.column_stack([moved, mean_cycle[:, 2] - mean_cycle[:, 2].mean()])
    matched = np.column_stack([matched_2d, np.zeros(PHASES)])
    per_axis = stats.axis_agreement(estimate, matched)
    table = {c: float(per_axis[c].mean()) for c in ("Mean", "S.D.", "RMS", "p-Value")}
    table["Correlation"] = float(per_axis["Correlation"][:2].mean())
    return DesignedPathResult(shape, turns, estimate, matched, table, per_axis)
