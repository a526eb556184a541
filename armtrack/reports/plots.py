"""Figures: traces like the paper's Figs. 5-7, error histograms, Bland-Altman, designed paths.

Every axis is labelled with its quantity and unit.  Plot functions return open Figure
objects: a notebook shows them (zoomable with ``%matplotlib widget`` in JupyterLab);
:func:`validation_figures` writes PNG files and closes its figures.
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
    return fig

_AXES = "xyz"


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


#: s; a recording longer than this is drawn sample by sample only over its first
#: :data:`EXCERPT` s (an hour of samples is a solid band), :func:`error_over_time` shows all
LONG_RECORDING = 120.0
EXCERPT = 60.0
#: most points a scatter plot draws (evenly spaced; its statistics use every sample)
MOST_POINTS = 20_000


def _excerpt(time, span: float | None) -> tuple[slice, str]:
    """The rows a trace draws and a note saying which part that is: all of a recording up
    to :data:`LONG_RECORDING` s, else its first ``span`` s (:data:`EXCERPT` by default)."""
    time = np.asarray(time, dtype=float)
    duration = float(time[-1] - time[0]) if len(time) else 0.0
    if span is None:
        span = EXCERPT if duration > LONG_RECORDING else None
    if span is None or span >= duration:
        return slice(None), ""
    stop = int(np.searchsorted(time, time[0] + span, side="right"))
    return slice(0, stop), f"first {span:g} s of {duration:.0f} s"


def traces(time, tracked: dict, reference: dict, joints=("wrist", "elbow"), title="",
           span: float | None = None):
    """Positions of both systems per axis (the paper's Fig. 7 layout); a Figure.

    ``span`` (s): draw the first ``span`` s only; by default all of a recording up to
    :data:`LONG_RECORDING` s and the first :data:`EXCERPT` s of a longer one (the title
    says so).
    """
    rows, note = _excerpt(time, span)
    time = np.asarray(time)[rows]
    fig, axes = plt.subplots(len(joints), 3, figsize=(12, 3.0 * len(joints)), sharex=True,
                             squeeze=False)
    for row, joint in enumerate(joints):
        for k, axis_name in enumerate(_AXES):
            ax = axes[row, k]
            ax.plot(time, 100 * reference[joint][rows, k], "k-", lw=1.2, label="optical")
            ax.plot(time, 100 * tracked[joint][rows, k], "o", ms=2.5, mfc="none", color="C3",
                    label="IMUs")
            ax.set_ylabel(f"{joint} {axis_name} (cm)")
            if row == len(joints) - 1:
                ax.set_xlabel("time (s)")
    axes[0, 0].legend(loc="best", fontsize=8)
    if title or note:
        fig.suptitle(", ".join(part for part in (title, note) if part))
    return _done(fig)


def error_over_time(time, tracked: dict, reference: dict, windows: int = 100, title: str = ""):
    """RMS error of each joint (cm, 3-D distance) and angle (deg) over consecutive windows
    of the recording (about ``windows`` of them, at least 1 s each): drift and bad
    stretches over a long session at a glance; a Figure."""
    time = np.asarray(time, dtype=float)
    # the time the samples cover: the last sample's period included
    duration = float(time[-1] - time[0] + np.median(np.diff(time))) if len(time) > 1 else 1.0
    width = max(1.0, duration / windows)
    count = max(1, int(np.ceil(duration / width - 1e-9)))
    index = np.minimum(((time - time[0]) / width + 1e-9).astype(int), count - 1)
    centres = time[0] + (np.arange(count) + 0.5) * width
    angles = [k for k in ("elbow_flexion", "forearm_rotation")
              if k in tracked and k in reference]
    fig, axes = plt.subplots(2 if angles else 1, 1, figsize=(10, 5.0 if angles else 2.8),
                             sharex=True, squeeze=False)

    def windowed(squared):
        ok = np.isfinite(squared)
        sums = np.bincount(index[ok], squared[ok], minlength=count)
        counts = np.bincount(index[ok], minlength=count)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.sqrt(sums / counts)

    for joint in (j for j in ("wrist", "elbow", "shoulder") if j in tracked and j in reference):
        error = np.sum((100 * (tracked[joint] - reference[joint])) ** 2, axis=1)
        axes[0, 0].plot(centres, windowed(error), "-", lw=1.2, label=joint)
    axes[0, 0].set_ylabel("position error, RMS (cm)")
    axes[0, 0].legend(fontsize=8, ncol=3)
    for key in angles:
        axes[1, 0].plot(centres, windowed((tracked[key] - reference[key]) ** 2), "-", lw=1.2,
                        label=key.replace("_", " "))
    if angles:
        axes[1, 0].set_ylabel("angle error, RMS (deg)")
        axes[1, 0].legend(fontsize=8, ncol=2)
    for ax in axes[:, 0]:
        ax.set_ylim(bottom=0)
    axes[-1, 0].set_xlabel(f"time (s), windows of {width:.3g} s")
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


def bland_altman(tracked: dict, reference: dict, joint: str = "wrist", agreement=None):
    """Bland-Altman plots of one joint per axis.  With ``agreement`` (the table of
    :func:`armtrack.validation.agreement.agreement_table`) the limits are the
    repeated-measures ones (Bland & Altman 2007); otherwise those of
    :func:`armtrack.validation.stats.bland_altman` (all samples pooled)."""
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.5))
    est_cm, ref_cm = 100 * tracked[joint], 100 * reference[joint]
    limits = stats.bland_altman(est_cm, ref_cm)
    repeated = None
    if agreement is not None and len(agreement):
        repeated = agreement[agreement.location == joint].set_index("quantity")
    for k, ax in enumerate(axes):
        est, ref = stats._pairs(est_cm[:, k], ref_cm[:, k])
        shown = slice(None, None, max(1, -(-len(est) // MOST_POINTS)))  # a long recording
        ax.scatter(0.5 * (est[shown, 0] + ref[shown, 0]), est[shown, 0] - ref[shown, 0], s=4,
                   alpha=0.4)
        row = limits.iloc[k]
        bias, lower, upper, kind = row.bias, row.lower, row.upper, "pooled"
        if repeated is not None and _AXES[k] in repeated.index and np.isfinite(
                repeated.loc[_AXES[k], "loa_low"]):
            r = repeated.loc[_AXES[k]]
            bias, lower, upper = 100 * r.bias, 100 * r.loa_low, 100 * r.loa_high
            kind = "repeated measures"
        step = shown.step
        ax.set_title(f"95 % limits, {kind}" + (f"; every {step}th of {len(est)} samples drawn"
                                                if step > 1 else ""), fontsize=9)
        for value, style, label in ((bias, "-", f"bias {bias:.2f}"),
                                    (lower, "--", f"lower {lower:.2f}"),
                                    (upper, "--", f"upper {upper:.2f}")):
            ax.axhline(value, color="k", linestyle=style, linewidth=1)
            ax.annotate(label, (1.0, value), xycoords=("axes fraction", "data"),
                        ha="right", va="bottom", fontsize=8)
        ax.set_xlabel(f"mean of IMU and optical {joint} {_AXES[k]} (cm)")
        ax.set_ylabel("IMU - optical (cm)")
    return _done(fig)


def angle_traces(time, tracked: dict, reference: dict, span: float | None = None):
    """Elbow flexion and forearm rotation of both systems (deg); a Figure or None.
    ``span`` as for :func:`traces`."""
    keys = [k for k in ("elbow_flexion", "forearm_rotation") if k in tracked and k in reference]
    if not keys:
        return None
    rows, note = _excerpt(time, span)
    time = np.asarray(time)[rows]
    fig, axes = plt.subplots(len(keys), 1, figsize=(10, 2.8 * len(keys)), sharex=True,
                             squeeze=False)
    for ax, key in zip(axes[:, 0], keys, strict=True):
        ax.plot(time, reference[key][rows], "k-", lw=1.2, label="optical")
        ax.plot(time, tracked[key][rows], "o", ms=2.5, mfc="none", color="C3", label="IMUs")
        ax.set_ylabel(f"{key.replace('_', ' ')} (deg)")
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=8)
    if note:
        fig.suptitle(note)
    return _done(fig)


def _titled(fig, title: str):
    """``fig`` laid out under ``title`` (none where empty); None where ``fig`` is."""
    if fig is None:
        return None
    if title:
        fig.suptitle(title, fontsize=10)
    return _done(fig)


def _panels_by_angle(table, width: float, height: float):
    """A figure of one panel per angle of ``table`` (its ``angle`` column, in the order
    they first appear; ``width`` x ``height`` in per panel) and each panel's
    ``(axes, angle, rows)``; ``(None, [])`` where ``table`` has no rows."""
    angles = list(dict.fromkeys(table["angle"]))
    if not angles:
        return None, []
    fig, axes = plt.subplots(1, len(angles), figsize=(width * len(angles), height),
                             squeeze=False)
    return fig, [(ax, angle, table[table["angle"] == angle])
                 for ax, angle in zip(axes[0], angles, strict=True)]


def repetition_ranges(table, title: str = ""):
    """Each repetition's range of motion over the session: one panel per angle of ``table``
    (:meth:`armtrack.tracking.repetitions.Repetitions.table`, deg), the range against the
    repetition's number from 0 deg, the session's mean dashed, so that a trend (fatigue,
    warming up) shows.  None where ``table`` is empty."""
    fig, panels = _panels_by_angle(table, 3.6, 3.2)
    for ax, angle, part in panels:
        ax.plot(part.repetition, part["range"], "o-", ms=4)
        ax.axhline(np.nanmean(part["range"]), color="k", linestyle="--", linewidth=1)
        # from 0, so that a degree's change reads as small beside a range of 90 deg
        ax.set_ylim(0.0, max(10.0, 1.15 * float(np.nanmax(part["range"]))))
        ax.set_title(angle, fontsize=9)
        ax.set_xlabel("repetition")
        ax.set_ylabel("range of motion (deg)")
        ax.xaxis.get_major_locator().set_params(integer=True)
    return _titled(fig, title)


def cycle_ranges(ranges, agreement=None, title: str = ""):
    """Bland-Altman plots of each repetition's range of motion: one panel per angle of
    ``ranges`` (``range_of_motion.tsv``, :mod:`armtrack.validation.ranges`), the IMU range
    minus the optical range (deg) against their mean, one point per cycle; the bias and 95 %
    limits are ``agreement``'s range rows where given (the classical limits over the
    cycles).  None where ``ranges`` is empty."""
    from armtrack.validation.ranges import RANGE_QUANTITY

    fig, panels = _panels_by_angle(ranges.dropna(subset=["difference"]), 5.5, 3.5)
    for ax, angle, part in panels:
        ax.scatter(0.5 * (part.imu_range + part.optical_range), part.difference, s=12)
        row = None
        if agreement is not None and len(agreement):
            found = agreement[(agreement.location == angle)
                              & (agreement.quantity == RANGE_QUANTITY)]
            row = found.iloc[0] if len(found) and np.isfinite(found.iloc[0].loa_low) else None
        if row is not None:
            for value, style, label in ((row.bias, "-", f"bias {row.bias:.2f}"),
                                        (row.loa_low, "--", f"lower {row.loa_low:.2f}"),
                                        (row.loa_high, "--", f"upper {row.loa_high:.2f}")):
                ax.axhline(value, color="k", linestyle=style, linewidth=1)
                ax.annotate(label, (1.0, value), xycoords=("axes fraction", "data"),
                            ha="right", va="bottom", fontsize=8)
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.set_title(f"{angle.replace('_', ' ')}: {len(part)} repetitions", fontsize=9)
        ax.set_xlabel("mean of IMU and optical range (deg)")
        ax.set_ylabel("IMU - optical range (deg)")
    return _titled(fig, title)


def validation_figures(result, out_dir: Path) -> dict:
    """The standard figures of a validation, written as PNG into ``out_dir``, each named as
    :data:`armtrack.reports.validation_files.FIGURES` names it (``angle_traces`` only where
    the validation has angles, ``range_of_motion`` where it has the ranges of repetitions)."""
    from armtrack.reports.validation_files import FIGURES

    time, tracked, reference = result.time, result.tracked, result.reference
    makers = {
        "traces": lambda: traces(time, tracked, reference, title=result.test),
        "error_histograms": lambda: error_histograms(tracked, reference),
        "bland_altman": lambda: bland_altman(tracked, reference, agreement=result.agreement),
        "angle_traces": lambda: angle_traces(time, tracked, reference),
        "error_over_time": lambda: error_over_time(time, tracked, reference),
        "range_of_motion": lambda: cycle_ranges(result.ranges, result.agreement,
                                                title=result.test),
    }
    written = {}
    for name in FIGURES:
        fig = makers[name]()
        if fig is not None:
            written[name] = _save(fig, Path(out_dir) / f"{name}.png")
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


def start_window(time, rates: dict, accelerations: dict, start_samples: int,
                 x_axis_from_down: dict | None = None):
    """The static start each calibration rests on: rate of turn (deg/s) and specific force
    magnitude (m/s^2) per sensor, the start window shaded; ``rates`` and
    ``accelerations`` map a sensor name to (N, 3) rad/s and m/s^2, ``x_axis_from_down``
    (optional) to the angle of its x axis from the downward vertical in the window (rad,
    :attr:`armtrack.tracking.calibration.StartWindow.x_axis_from_down`), shown in the
    legend."""
    fig, axes = plt.subplots(2, 1, figsize=(10, 4.5), sharex=True)
    for name in rates:
        label = name if not x_axis_from_down else (
            f"{name} (x axis {np.rad2deg(x_axis_from_down[name]):.0f} deg from down)")
        axes[0].plot(time, np.rad2deg(np.linalg.norm(rates[name], axis=1)), lw=0.8,
                     label=label)
        axes[1].plot(time, np.linalg.norm(accelerations[name], axis=1), lw=0.8, label=name)
    for ax in axes:
        ax.axvspan(time[0], time[min(start_samples, len(time) - 1)], color="0.85",
                   label="static start")
    axes[0].set_ylabel("|rate of turn| (deg/s)")
    axes[1].set_ylabel("|specific force| (m/s^2)")
    axes[1].set_xlabel("time (s)")
    axes[0].legend(fontsize=8)
    return _done(fig)


def elbow_constraint(time, misfit, flexion, min_flexion: float):
    """The elbow's constraint over a recording: how far the tracked forearm leaves the
    plane its elbow flexes in (deg; ``misfit`` and ``flexion`` (N,) rad,
    :func:`armtrack.tracking.kinematics.elbow_constraint_misfit`), shaded where the elbow
    is straighter than ``min_flexion`` (rad), where the constraint shows little."""
    fig, ax = plt.subplots(figsize=(10, 2.8))
    misfit_deg = np.rad2deg(misfit)
    bent = flexion >= min_flexion
    ax.plot(time, misfit_deg, lw=0.8, color="C0")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.fill_between(time, 0, 1, where=~bent, transform=ax.get_xaxis_transform(),
                    color="0.6", alpha=0.25, lw=0, label="elbow nearly straight")
    if bent.any():
        rms = float(np.sqrt(np.nanmean(misfit_deg[bent] ** 2)))
        ax.set_title(f"RMS with the elbow bent: {rms:.1f} deg", fontsize=9)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("forearm out of the\nflexion plane (deg)")
    ax.legend(fontsize=8, loc="upper right")
    return _done(fig)


def joint_angles(time, angles: dict, raised=None, title: str = ""):
    """The joint angles over a recording: the elbow's (flexion, forearm rotation) above,
    the shoulder's (ISB plane of elevation, elevation, axial rotation) below, where
    ``angles`` holds them (deg, (N,) each, keyed by
    :data:`armtrack.tracking.range_of_motion.ANGLE_NAMES`).  ``raised`` (N,) bool: where
    the arm is raised enough for the plane of elevation and the axial rotation to mean
    something; they are drawn only there, the rest shaded.  Long recordings as for
    :func:`traces`."""
    rows, note = _excerpt(time, None)
    time = np.asarray(time)[rows]
    panels = [[k for k in ("elbow flexion", "forearm rotation") if k in angles],
              [k for k in ("shoulder plane of elevation", "shoulder elevation",
                           "shoulder axial rotation") if k in angles]]
    panels = [keys for keys in panels if keys]
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 2.9 * len(panels)), sharex=True,
                             squeeze=False)
    hanging = None if raised is None else ~np.asarray(raised, dtype=bool)[rows]
    for ax, keys in zip(axes[:, 0], panels, strict=True):
        for key in keys:
            values = np.asarray(angles[key], dtype=float)[rows]
            if hanging is not None and key in ("shoulder plane of elevation",
                                               "shoulder axial rotation"):
                values = np.where(hanging, np.nan, values)
            ax.plot(time, values, lw=1, label=key)
        ax.set_ylabel("angle (deg)")
        ax.legend(fontsize=8, loc="best")
        if hanging is not None and keys is panels[-1] and hanging.any():
            ax.fill_between(time, 0, 1, where=hanging, transform=ax.get_xaxis_transform(),
                            color="0.6", alpha=0.2, lw=0)
    axes[-1, 0].set_xlabel("time (s)")
    if title or note:
        fig.suptitle(" ".join(part for part in (title, note) if part), fontsize=10)
    return _done(fig)


def heading_correction(time, correction):
    """The forearm's heading correction (deg) over time: the turn onto the upper arm's
    heading found by the elbow's constraint without magnetometers
    (:mod:`armtrack.tracking.relative_heading`), or the hinge constraint's smooth
    correction."""
    fig, ax = plt.subplots(figsize=(10, 2.8))
    ax.plot(time, np.rad2deg(correction), lw=1)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("heading correction (deg)")
    return _done(fig)


def shoulder_smoother(time, path, weight, rest, title: str = ""):
    """The shoulder path (cm) with what pinned it: the weight of the measured acceleration
    (log scale) and the zero-velocity samples (shaded); ``title``: what set the path
    (:meth:`armtrack.tracking.shoulder.ShoulderFit.why`)."""
    fig, axes = plt.subplots(2, 1, figsize=(10, 4.5), sharex=True)
    if title:
        axes[0].set_title(title, fontsize=9)
    for k, axis_name in enumerate(_AXES):
        axes[0].plot(time, 100 * path[:, k], lw=1, label=axis_name)
    axes[0].set_ylabel("shoulder (cm)")
    axes[0].legend(fontsize=8, ncol=3)
    axes[1].semilogy(time, weight, lw=0.8, color="C4")
    axes[1].set_ylabel("weight (1/(m/s^2)^2)")
    axes[1].set_xlabel("time (s)")
    for ax in axes:
        ax.fill_between(time, 0, 1, where=rest, transform=ax.get_xaxis_transform(),
                        color="0.6", alpha=0.25, lw=0, label="zero velocity")
    return _done(fig)


def lambda_regression(time, sa_rate, sb_rate, lam):
    """The paper's λ fit (eq. 9): per world axis, ``dSa/dt`` against ``dSb/dt`` (m/s) with
    the fitted slope λ, and the residual ``dSa/dt - λ dSb/dt`` over time (s)."""
    lam = np.asarray(lam, dtype=float)
    fig, axes = plt.subplots(2, 3, figsize=(11, 5.5))
    for k, axis_name in enumerate(_AXES):
        ax = axes[0, k]
        ax.plot(sb_rate[:, k], sa_rate[:, k], ".", ms=1.5, alpha=0.4, color="C0")
        reach = np.nanmax(np.abs(sb_rate[:, k])) if len(sb_rate) else 1.0
        ax.plot([-reach, reach], [-lam[k] * reach, lam[k] * reach], color="C3",
                label=f"λ{k + 1}{k + 1} = {lam[k]:.3f}")
        ax.set_xlabel(f"dSb/dt, {axis_name} (m/s)")
        ax.set_ylabel(f"dSa/dt, {axis_name} (m/s)")
        ax.legend(fontsize=8)
        axes[1, k].plot(time, sa_rate[:, k] - lam[k] * sb_rate[:, k], lw=0.6, color="C2")
        axes[1, k].set_xlabel("time (s)")
        axes[1, k].set_ylabel("residual (m/s)")
    fig.tight_layout()
    return _done(fig)


def sync_correlation(candidates_s, scores, best_s: float, signal: str = ""):
    """Normalised cross-correlation against the clock offset tried; the chosen offset marked."""
    fig, ax = plt.subplots(figsize=(8, 2.8))
    finite = np.isfinite(scores)
    ax.plot(candidates_s[finite], scores[finite], lw=1)
    ax.axvline(best_s, color="C3", lw=1, label=f"lag {best_s:+.3f} s")
    ax.set_xlabel("optical clock offset (s)")
    ax.set_ylabel(f"correlation{' of ' + signal.replace('_', ' ') if signal else ''}")
    ax.legend(fontsize=8)
    return _done(fig)


def stick_figures(time, tracked: dict, reference: dict | None = None, instants=None,
                  count: int = 4):
    """The arm as sticks (shoulder-elbow-wrist, m) at a few instants, one 3-D panel each,
    IMUs in red beside the optical reference in black; ``tracked`` and ``reference`` map
    ``shoulder``, ``elbow``, ``wrist`` to (N, 3) in one frame; ``instants`` are s."""
    time = np.asarray(time, dtype=float)
    if instants is None:
        instants = np.linspace(time[0], time[-1], count + 2)[1:-1]
    joints = ("shoulder", "elbow", "wrist")
    fig = plt.figure(figsize=(3.2 * len(instants), 3.6))
    everything = [tracked[j] for j in joints] + ([reference[j] for j in joints]
                                                 if reference else [])
    stacked = np.vstack(everything)
    centre = np.nanmean(stacked, axis=0)
    half = 0.55 * np.nanmax(np.ptp(stacked[np.all(np.isfinite(stacked), axis=1)], axis=0))
    for i, instant in enumerate(instants):
        k = int(np.argmin(np.abs(time - instant)))
        ax = fig.add_subplot(1, len(instants), i + 1, projection="3d")
        for source, colour, label in ((reference, "k", "optical"), (tracked, "C3", "IMUs")):
            if source is None:
                continue
            points = np.array([source[j][k] for j in joints])
            ax.plot(*points.T, "-o", color=colour, ms=3, lw=2, label=label)
        for axis_index, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
            setter(centre[axis_index] - half, centre[axis_index] + half)
        ax.set_title(f"t = {time[k]:.1f} s", fontsize=9)
        ax.set_xlabel("x (m)", fontsize=8)
        ax.set_ylabel("y (m)", fontsize=8)
        ax.set_zlabel("z (m)", fontsize=8)
        ax.tick_params(labelsize=6)
    fig.axes[0].legend(fontsize=8, loc="upper left")
    return _done(fig)
