"""Figures: traces like the paper's Figs. 5-7, error histograms, Bland-Altman, designed paths.

Every axis is labelled with its quantity and unit.  Plot functions return closed Figure
objects (shown where they are displayed, not again by a notebook's inline backend);
:func:`validation_figures` returns the files written.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

if "ipykernel" not in sys.modules:  # scripts and the CLI write files; notebooks keep inline
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from armtrack.validation import stats  # noqa: E402


def _done(fig):
    fig.tight_layout()
    plt.close(fig)
    return fig

_AXES = "xyz"


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def traces(time, tracked: dict, reference: dict, joints=("wrist", "elbow"), title=""):
    """Positions of both systems per axis (the paper's Fig. 7 layout); a Figure."""
    fig, axes = plt.subplots(len(joints), 3, figsize=(12, 3.0 * len(joints)), sharex=True,
                             squeeze=False)
    for row, joint in enumerate(joints):
        for k, axis_name in enumerate(_AXES):
            ax = axes[row, k]
            ax.plot(time, 100 * reference[joint][:, k], "k-", lw=1.2, label="optical")
            ax.plot(time, 100 * tracked[joint][:, k], "o", ms=2.5, mfc="none", color="C3",
                    label="IMUs")
            ax.set_ylabel(f"{joint} {axis_name} (cm)")
            if row == len(joints) - 1:
                ax.set_xlabel("time (s)")
    axes[0, 0].legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    return _done(fig)


def positions(time, joints: dict, title: str = ""):
    """Joint positions per axis (cm), one system (the paper's Fig. 6 layout); a Figure."""
    names = list(joints)
    fig, axes = plt.subplots(len(names), 3, figsize=(12, 3.0 * len(names)), sharex=True,
                             squeeze=False)
    for row, joint in enumerate(names):
        for k, axis_name in enumerate(_AXES):
            axes[row, k].plot(time, 100 * joints[joint][:, k], lw=1)
            axes[row, k].set_ylabel(f"{joint} {axis_name} (cm)")
            if row == len(names) - 1:
                axes[row, k].set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    return _done(fig)


def error_histograms(tracked: dict, reference: dict, joints=("wrist", "elbow", "shoulder")):
    """Histograms of the position errors per joint and axis (cm); a Figure."""
    fig, axes = plt.subplots(1, len(joints), figsize=(4 * len(joints), 3.2), squeeze=False)
    for ax, joint in zip(axes[0], joints, strict=True):
        err = 100 * (tracked[joint] - reference[joint])
        for k, axis_name in enumerate(_AXES):
            values = err[:, k][np.isfinite(err[:, k])]
            ax.hist(values, bins=30, alpha=0.5, label=axis_name)
        ax.set_xlabel(f"{joint} error (cm)")
        ax.set_ylabel("samples")
        ax.legend(fontsize=8)
    return _done(fig)


def bland_altman(tracked: dict, reference: dict, joint: str = "wrist"):
    """Bland-Altman plots of one joint per axis, with the limits of
    :func:`armtrack.validation.stats.bland_altman` (the ones ``bland_altman.tsv`` holds)."""
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.5))
    est_cm, ref_cm = 100 * tracked[joint], 100 * reference[joint]
    limits = stats.bland_altman(est_cm, ref_cm)
    for k, ax in enumerate(axes):
        est, ref = stats._pairs(est_cm[:, k], ref_cm[:, k])
        ax.scatter(0.5 * (est[:, 0] + ref[:, 0]), est[:, 0] - ref[:, 0], s=4, alpha=0.4)
        row = limits.iloc[k]
        for value, style, label in ((row.bias, "-", f"bias {row.bias:.2f}"),
                                    (row.lower, "--", f"-1.96 SD {row.lower:.2f}"),
                                    (row.upper, "--", f"+1.96 SD {row.upper:.2f}")):
            ax.axhline(value, color="k", linestyle=style, linewidth=1)
            ax.annotate(label, (1.0, value), xycoords=("axes fraction", "data"),
                        ha="right", va="bottom", fontsize=8)
        ax.set_xlabel(f"mean of IMU and optical {joint} {_AXES[k]} (cm)")
        ax.set_ylabel("IMU - optical (cm)")
    return _done(fig)


def angle_traces(time, tracked: dict, reference: dict):
    """Elbow flexion and forearm rotation of both systems (deg); a Figure or None."""
    keys = [k for k in ("elbow_flexion", "forearm_rotation") if k in tracked and k in reference]
    if not keys:
        return None
    fig, axes = plt.subplots(len(keys), 1, figsize=(10, 2.8 * len(keys)), sharex=True,
                             squeeze=False)
    for ax, key in zip(axes[:, 0], keys, strict=True):
        ax.plot(time, reference[key], "k-", lw=1.2, label="optical")
        ax.plot(time, tracked[key], "o", ms=2.5, mfc="none", color="C3", label="IMUs")
        ax.set_ylabel(f"{key.replace('_', ' ')} (deg)")
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=8)
    return _done(fig)


def validation_figures(result, out_dir: Path) -> dict:
    """The standard figures of a validation, written as PNG into ``out_dir``."""
    out = Path(out_dir)
    written = {
        "traces": _save(traces(result.time, result.tracked, result.reference,
                               title=result.test), out / "traces.png"),
        "error_histograms": _save(error_histograms(result.tracked, result.reference),
                                  out / "error_histograms.png"),
        "bland_altman": _save(bland_altman(result.tracked, result.reference),
                              out / "bland_altman.png"),
    }
    fig = angle_traces(result.time, result.tracked, result.reference)
    if fig is not None:
        written["angle_traces"] = _save(fig, out / "angle_traces.png")
    return written


def orientation_traces(time, upper_euler, fore_euler):
    """Euler angles of both segments (deg), the paper's Fig. 5 layout; a Figure."""
    fig, axes = plt.subplots(2, 3, figsize=(12, 5), sharex=True)
    for row, (name, euler) in enumerate((("forearm", fore_euler), ("upper arm", upper_euler))):
        for k in range(3):
            axes[row, k].plot(time, euler[:, k], lw=1)
            axes[row, k].set_ylabel(f"{name} Euler {_AXES[k]} (deg)")
    for k in range(3):
        axes[1, k].set_xlabel("time (s)")
    return _done(fig)


def designed_path(mean_path_2d: np.ndarray, template_2d: np.ndarray, title: str = ""):
    """The mean wrist path over the printed template, in the drawing plane (cm)."""
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot(100 * template_2d[:, 0], 100 * template_2d[:, 1], "k-", lw=1.5, label="template")
    ax.plot(100 * mean_path_2d[:, 0], 100 * mean_path_2d[:, 1], "C3-", lw=1.2,
            label="mean wrist path")
    ax.set_aspect("equal")
    ax.set_xlabel("in-plane x (cm)")
    ax.set_ylabel("in-plane y (cm)")
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    return _done(fig)
