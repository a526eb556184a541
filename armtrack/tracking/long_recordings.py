"""Tracking of long recordings (hours to days at home) in bounded memory.

A recording is read a chunk at a time and kept, in SI units with its short gaps
interpolated, in a temporary file (``8 x 9`` bytes a sample per 9-D sensor).  Every step of
whole-recording tracking (:func:`armtrack.tracking.pipeline.track`) is then done either by
a recursion that carries its state from one chunk to the next, or on windows of rows with
enough context each side for the local operations (the heading correction's Gaussian
window, the shoulder smoother's rest and quiet tests, second differences):

1. orientation: offline VQF per sensor and gap-free stretch, chunk by chunk
   (:mod:`armtrack.tracking.streamed_vqf`, equal to ``vqf.offlineVQF``);
2. per window: the rolls (the upper-arm roll from the flexion lean summed over the first
   stretch, as whole-recording tracking finds it), the heading correction, the shoulder
   smoother's inputs (the start window's gravity, biases and noise floors held throughout)
   and its normal equations for the window's rows, at the smoother's own rate
   (:mod:`armtrack.tracking.smoother_rate`: every second row at 100 Hz; windows start on
   those rows);
3. the shoulder path per stretch, solved block by block (:mod:`armtrack.tracking.
   shoulder_blocks`, the same solution as the whole banded solve), re-solved with the tight
   prior when implausible, as whole-recording tracking does;
4. joint positions and angles per window, yielded as they are done.

Equal to whole-recording tracking to rounding (``tests/tracking/test_long_recordings.py``:
under 1e-9 m and 1e-9 deg on realistic reaching, continuous shrugs, gaps, 6-D).  The
paper's pipeline (``zhou2008``: strapdown integration and zero-phase filters from the
start, the λ estimator's windows) is tracked whole.  Temporary files took about 0.12 GB per
hour of a two-sensor 100 Hz recording (under 0.48 GB at most on 4 h, the output included),
measured before the shoulder rhythm's band-passed targets were kept too: they add 32 bytes
a sample (by count: 0.012 GB an hour at 100 Hz).
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, replace

import numpy as np

from armtrack.core import signals
from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.core.row_store import RowStore
from armtrack.io import arm_side, bids
from armtrack.tracking import (
    calibration,
    elbow_axes,
    kinematics,
    shoulder,
    shoulder_blocks,
    smoother_rate,
)
from armtrack.tracking import pipeline as whole
from armtrack.tracking.imu_checks import ImuChecks
from armtrack.tracking.relative_heading import (
    RelativeHeading,
    estimate_relative_heading,
    turned_forearm,
    warn_if_ambiguous,
)
from armtrack.tracking.streamed_vqf import Workspace, stored_offline_vqf

#: s of rows each window writes (small windows stay in cache: on 4 h at 100 Hz, 300 s
#: windows took 13 s, 1200 s windows 16 s; with 10-s margins 600 s windows cost the CPU
#: time 300 s windows with 4-s margins did, 300 s ones 7 % more), and with the heading
#: correction's margins
WINDOW_DURATION = 600.0
HINGE_WINDOW_DURATION = 600.0
#: s of context each side of a window with the heading correction (three passes of a
#: Gaussian window reaching 4 S.D. = 16 s: 20 s left 0.016 deg), and without it (the
#: shoulder rhythm's band-pass reaches 3.2 s into an acceleration whose slow error was
#: removed with a window reaching 6 s (shoulder.slow_part): 9.2 s; the rest tests 1.6 s)
HINGE_MARGIN_DURATION = 60.0
MARGIN_DURATION = 10.0
#: recordings longer than this (s) are tracked in windows by ``armtrack track`` (1 h whole
#: takes 0.6 GB; in windows 0.24 GB, 0-8 % slower: reports/benchmarks.md)
WHOLE_RECORDING_DURATION = 75 * 60.0
#: rows read from the file at a time
READ_ROWS = 65_536
#: rows of the smallest window (a stretch's remainder joins the window before)
MIN_CORE_ROWS = 8
METHODS = ("armtrack", "vqf")


@dataclass
class Window:
    """One window of a long recording.

    Attributes
    ----------
    stretch : int
        Index of the gap-free stretch it lies in.
    core : slice
        Rows it writes.
    context : slice
        Rows it processes (the core with margins, inside the stretch).
    """

    stretch: int
    core: slice
    context: slice


def plan_windows(stretches: list[slice], core_rows: int, margin_rows: int) -> list[Window]:
    """Windows covering every gap-free stretch (rows), in row order: ``core_rows`` written
    per window, ``margin_rows`` of context each side (within the stretch).  With both a
    multiple of a block-wise smoother's block, every context starts on the block grid of
    its stretch, so the smoother sees the blocks it sees on the whole stretch."""
    windows = []
    for index, stretch in enumerate(stretches):
        begin = stretch.start
        while begin < stretch.stop:
            stop = begin + core_rows
            if stretch.stop - stop < MIN_CORE_ROWS:  # no sliver of a last window
                stop = stretch.stop
            core = slice(begin, stop)
            begin = stop
            context = slice(max(stretch.start, core.start - margin_rows),
                            min(stretch.stop, core.stop + margin_rows))
            windows.append(Window(index, core, context))
    return windows


@dataclass
class StoredRecording:
    """A recording read chunk by chunk into a :class:`RowStore`.

    Attributes
    ----------
    head : bids.Recording
        Its first chunk (metadata, path, subject, the start window).
    samples : int
        Rows.
    store : RowStore
        Each sensor's :func:`~armtrack.tracking.pipeline.sensor_columns`, side by side.
    columns : dict of str to slice
        Each sensor's columns in the store.
    reports : dict of str to GapReport
        Each sensor's gaps over the whole recording.
    increments, rate_timing : str
        What orientation is fed and how its rates are timed.
    """

    head: bids.Recording
    samples: int
    store: RowStore
    columns: dict
    reports: dict
    increments: str
    rate_timing: str

    @property
    def fs(self) -> float:
        return self.head.sampling_frequency

    @property
    def source(self) -> str:
        return str(self.head.path or "recording")

    def arrays(self, rows: slice) -> dict:
        """``(acc, gyr, mag)`` per sensor for ``rows`` ((M, 3) each, SI, short gaps
        interpolated; mag None without a magnetometer)."""
        values = self.store.read(rows)
        return {name: _split(values[:, cols]) for name, cols in self.columns.items()}


def _split(columns: np.ndarray) -> tuple:
    mag = np.ascontiguousarray(columns[:, 6:9]) if columns.shape[1] == 9 else None
    return np.ascontiguousarray(columns[:, 0:3]), np.ascontiguousarray(columns[:, 3:6]), mag


def store_recording(chunks: Iterable[bids.Recording], points=whole.SENSORS, *,
                    increments: str | None = None, rate_timing: str | None = None,
                    directory=None, shared: bool = False) -> StoredRecording:
    """Check a recording given as consecutive chunks and keep it in a temporary file
    (``shared``: a named one another process can read, :meth:`RowStore.shared`).

    Runs the checks of :class:`~armtrack.tracking.imu_checks.ImuChecks` and gives the gap
    warnings whole-recording tracking gives.  The first chunk must hold the static start.
    """
    checks = ImuChecks(points)
    store = head = None
    masks = {name: [] for name in points}
    columns = {}
    feed = timing = None
    first = 0
    try:
        for chunk in chunks:
            found = checks.update(chunk)
            if head is None:
                head = chunk
                feed = whole.increments_of(chunk, increments)
                timing = whole.rate_timing_of(chunk, rate_timing, feed)
            parts = [whole.sensor_columns(found[name], chunk.sampling_frequency, feed)
                     for name in points]
            if store is None:
                offset = 0
                for name, part in zip(points, parts, strict=True):
                    columns[name] = slice(offset, offset + part.shape[1])
                    offset += part.shape[1]
                store = (RowStore.shared(offset, directory) if shared
                         else RowStore(offset, directory))
            for name, part in zip(points, parts, strict=True):
                masks[name].append(~np.all(np.isfinite(part), axis=1))
            store.write(first, np.hstack(parts))
            first += chunk.n_samples
        if head is None:
            raise ArmtrackError(None, "no samples")
        checks.finish()
    except BaseException:
        if store is not None:
            store.close()
        raise
    fs = head.sampling_frequency
    reports = {}
    for name in points:
        missing = np.concatenate(masks[name])
        reports[name] = signals.gap_report(missing, fs, whole.MAX_INTERPOLATED_GAP)
        _interpolate(store, columns[name], reports[name].filled)
        signals.warn_interpolated(reports[name].filled, f"{head.path or 'recording'} {name}")
    return StoredRecording(head, first, store, columns, reports, feed, timing)


def _interpolate(store: RowStore, columns: slice, filled: np.ndarray) -> None:
    """Interpolate a sensor's short gaps in the store, linearly between their neighbours
    (as :func:`armtrack.core.signals.fill_gaps` does)."""
    for start, stop in signals.nan_runs(filled):
        rows = slice(start - 1, stop + 1)
        block = store.read(rows)
        ends = [0, len(block) - 1]
        for column in range(columns.start, columns.stop):
            block[1:-1, column] = np.interp(np.arange(1, len(block) - 1), ends,
                                            block[ends, column])
        store.write(rows.start, block)


def _rows(seconds: float, fs: float, step: int) -> int:
    return max(step, int(round(seconds * fs / step)) * step)


def _progress(total: int, show: bool, what: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=what, unit="step", disable=not show, mininterval=0.5)


def stored_start_gyro_biases(stored: StoredRecording, method: str) -> dict[str, np.ndarray]:
    """:func:`armtrack.tracking.pipeline.gyro_biases_of` the stored recording's static
    start (its first rows, as the whole recording's tracking takes them)."""
    rows = stored.store.read(slice(0, min(stored.samples,
                                          calibration.start_window_rows(stored.fs))))
    arrays = {name: (rows[:, columns][:, 0:3], rows[:, columns][:, 3:6], None)
              for name, columns in stored.columns.items()}
    return whole.gyro_biases_of(method, arrays, stored.fs)


def stretch_orientations(stored: StoredRecording, stretches: list[slice], midpoint: bool,
                         directory=None, progress=None, *, magnetometer: bool = True,
                         worker=None, gyro_bias: dict | None = None) -> dict[str, RowStore]:
    """Pass 1: each sensor's offline VQF orientation over each stretch
    (:func:`~armtrack.tracking.streamed_vqf.stored_offline_vqf`), ``world_from_sensor``
    quaternions in one :class:`RowStore` (4 columns) per sensor.  ``midpoint``: feed
    mid-step rates (instantaneous rates, as :func:`armtrack.tracking.orientation.
    vqf_orientation` does); ``magnetometer`` False: 6-D even where there is one.
    ``worker``: an :class:`~armtrack.tracking.orientation_worker.OrientationWorker` that
    filters the last sensor meanwhile, if the recording is in a shared store
    (:func:`store_recording` with ``shared``).  ``gyro_bias``: ``{name: (3,) rad/s}`` taken
    off each named sensor's rate (:func:`stored_start_gyro_biases`)."""
    names = list(stored.columns)
    gyro_bias = gyro_bias or {}
    stores = {}
    remote = None
    workspace = Workspace(directory)

    def filter_here(name, done=None):
        stored_offline_vqf(stored.store, stored.columns[name], stretches, stored.fs,
                           stores[name], midpoint=midpoint, magnetometer=magnetometer,
                           workspace=workspace, done=done, gyro_bias=gyro_bias.get(name))

    try:
        if worker is not None and len(names) > 1 and stored.store.path is not None:
            stored.store.flush()
            stores[names[-1]] = RowStore.shared(4, directory)  # closed with the others
            if worker.send_stored(stored.store, stored.columns[names[-1]], stretches,
                                  stored.fs, stores[names[-1]], midpoint=midpoint,
                                  magnetometer=magnetometer, directory=directory,
                                  gyro_bias=gyro_bias.get(names[-1])):
                remote = names[-1]
            else:
                stores.pop(names[-1]).close()
        for name in names:
            if name != remote:
                stores[name] = RowStore(4, directory)
                filter_here(name, None if progress is None else progress.update)
        if remote is not None:
            done_there = worker.receive_stored()
            stored.store.unshare()  # the worker is done with both files
            stores[remote].unshare()
            if not done_there:  # the worker failed: every row filtered again here
                filter_here(remote)
            if progress is not None:
                progress.update(len(stretches))
    except BaseException:
        for store in stores.values():
            store.close()
        raise
    finally:
        workspace.close()
    return stores


def flexion_lean(quats: dict[str, RowStore], stretch: slice,
                 rows: int = 65_536) -> calibration.FlexionLean:
    """The flexion lean of a stretch (the upper-arm roll's evidence), read in chunks."""
    lean = calibration.FlexionLean(np.zeros(2), 0)
    for begin in range(stretch.start, stretch.stop, rows):
        part = slice(begin, min(begin + rows, stretch.stop))
        lean = lean + calibration.FlexionLean.of(quats["upper_arm"].read(part),
                                                 quats["forearm"].read(part))
    return lean


def _check_options(source: str, method: str, mode: str) -> None:
    if method not in METHODS:
        raise ArmtrackError(source, f"method {method} tracks a recording whole (strapdown "
                            f"from the start); in windows: {', '.join(METHODS)}")
    if mode not in ("estimate", "fixed"):
        raise ArmtrackError(source, f"shoulder mode {mode} tracks a recording whole; in "
                            "windows: estimate, fixed")


def _gap_result(rows: slice, fs: float, info: whole.TrackInfo) -> whole.TrackResult:
    """NaN rows of a long gap between stretches."""
    n = rows.stop - rows.start

    def nan(*shape):
        return np.full((n, *shape), np.nan)

    return whole.TrackResult(time=np.arange(rows.start, rows.stop) / fs, wrist=nan(3),
                             elbow=nan(3), shoulder=nan(3), elbow_flexion=nan(),
                             forearm_rotation=nan(), shoulder_angles=nan(3),
                             upper_arm=nan(4), forearm=nan(4),
                             interpolated=np.zeros(n, dtype=bool), info=info)


def track_windows(chunks: Iterable[bids.Recording], upper_arm_length: float,
                  forearm_length: float, method: str = whole.DEFAULT_METHOD, *,
                  shoulder_mode: str | None = None, rate_timing: str | None = None,
                  increments: str | None = None, hinge_correction: bool | None = None,
                  window: float | None = None, margin: float | None = None,
                  progress: bool = False, directory=None,
                  fit_axes: bool = True, side: str | None = None, orientation_worker=None,
                  axes_calibration=None, relative_heading: bool | None = None
                  ) -> Iterator[whole.TrackResult]:
    """Track a long recording window by window, in bounded memory.

    Parameters
    ----------
    chunks : iterable of bids.Recording
        The recording's consecutive chunks (:func:`armtrack.io.bids.iter_motion`); the first
        holds the static start.
    upper_arm_length, forearm_length, method, shoulder_mode, rate_timing, increments, \
hinge_correction, fit_axes, side, axes_calibration, relative_heading
        As :func:`armtrack.tracking.pipeline.track` (methods :data:`METHODS`, shoulder
        ``estimate`` or ``fixed``; the side named by the first chunk when not given).
    window : float, optional
        s of rows each window writes (default :data:`WINDOW_DURATION`, or
        :data:`HINGE_WINDOW_DURATION` with the heading correction).
    margin : float, optional
        s of context each side (default :data:`HINGE_MARGIN_DURATION` with the heading
        correction, else :data:`MARGIN_DURATION`).
    progress : bool
        Show a progress bar (tqdm) over the windows of both passes.
    directory : str or Path, optional
        Folder for the temporary files (the system's temporary folder by default).
    orientation_worker : OrientationWorker, optional
        A second process that filters one sensor while this one filters the other
        (:mod:`armtrack.tracking.orientation_worker`): the same rows, sooner on two cores.

    Yields
    ------
    TrackResult
        Consecutive rows, one window (or one long gap) at a time; ``info`` describes those
        rows (the calibration is the whole recording's).
    """
    chunks = iter(chunks)
    first = next(chunks, None)
    arm = "right" if first is None else arm_side.side_of(first, side)
    chunks = itertools.chain([] if first is None else [first], chunks)
    axes_prior = whole.axes_prior_of(axes_calibration, method, fit_axes,
                                     None if first is None else first.subject, arm,
                                     str(getattr(first, "path", None) or "recording"))
    if arm == "left":  # tracked as its mirror image, a right arm (pipeline.track)
        chunks = (arm_side.mirror_recording(chunk) for chunk in chunks)
    for result in _track_right_arm(chunks, upper_arm_length, forearm_length, method,
                                   shoulder_mode, rate_timing, increments, hinge_correction,
                                   window, margin, progress, directory, fit_axes,
                                   orientation_worker, axes_prior, relative_heading):
        result = replace(result, info=replace(result.info, side=arm))
        yield result.mirrored() if arm == "left" else result


def _track_right_arm(chunks, upper_arm_length, forearm_length, method, shoulder_mode,
                     rate_timing, increments, hinge_correction, window, margin, progress,
                     directory, fit_axes, worker=None, axes_prior=None, relative_heading=None
                     ) -> Iterator[whole.TrackResult]:
    """:func:`track_windows` of a right arm's chunks."""
    mode = shoulder_mode or whole.DEFAULT_SHOULDER.get(method, "estimate")
    _check_options("recording", method, mode)
    if worker is not None:  # it readies its filter while this process reads
        worker.prepare_stored()
    stored = store_recording(chunks, increments=increments, rate_timing=rate_timing,
                             directory=directory, shared=worker is not None)
    source, fs = stored.source, stored.fs
    quats = None
    try:
        whole.check_lengths(source, upper_arm_length, forearm_length)
        start = int(round(calibration.START_DURATION * fs))
        stretches = whole.gap_free_stretches(list(stored.reports.values()), stored.samples,
                                             fs, source, start=start)
        names = list(stored.columns)
        has_mag = [stored.columns[n].stop - stored.columns[n].start == 9 for n in names]
        six_d = not all(has_mag)
        relative_heading = whole.relative_heading_for(relative_heading, six_d, method)
        # the hinge correction may run on any stretch whose relative heading is not found
        hinge_margins = six_d if hinge_correction is None else hinge_correction
        # contexts start on the heading correction's block grid (calibration.smooth_slowly)
        # and on the shoulder smoother's rows (smoother_rate)
        step = math.lcm(max(1, int(calibration.HINGE_SMOOTHING * fs // 8)),
                        smoother_rate.smoother_step(fs))
        if margin is None:
            margin = HINGE_MARGIN_DURATION if hinge_margins else MARGIN_DURATION
        if window is None:
            window = HINGE_WINDOW_DURATION if hinge_margins else WINDOW_DURATION
        windows = plan_windows(stretches, _rows(window, fs, step), _rows(margin, fs, step))
        with _progress(len(windows) + len(names) * len(stretches), progress,
                       "tracking") as bar:
            midpoint = method == "armtrack" and stored.rate_timing == "instant"
            gyro_bias = stored_start_gyro_biases(stored, method)
            quats = stretch_orientations(stored, stretches, midpoint, directory, bar,
                                         worker=worker, gyro_bias=gyro_bias)
            headings = {k: turn_stored_forearm(quats, stretch, fs, start if k == 0 else 1)
                        for k, stretch in enumerate(stretches)} if relative_heading else {}
            warn_if_ambiguous(list(headings.values()), source)
            hinge = {k for k in range(len(stretches))
                     if whole.hinge_for(hinge_correction, six_d,
                                        k in headings and headings[k].anchored)}
            lean = flexion_lean(quats, stretches[0])
            yield from _track_pass(stored, stretches, windows, quats, lean, method, mode,
                                   (upper_arm_length, forearm_length), start,
                                   hinge, bar, directory, fit_axes, axes_prior, headings,
                                   gyro_bias)
    finally:
        stored.store.close()
        for store in (quats or {}).values():
            store.close()


def turn_stored_forearm(quats: dict[str, RowStore], stretch: slice, fs: float, start: int,
                        rows: int = 65_536) -> RelativeHeading:
    """The forearm's relative heading over a stretch (:mod:`armtrack.tracking.
    relative_heading`, read from the orientation stores), and, where it was found, the
    forearm's stored orientation turned by it, in chunks."""
    def read(part: slice):
        at = slice(stretch.start + part.start, stretch.start + part.stop)
        return quats["upper_arm"].read(at), quats["forearm"].read(at)

    found = estimate_relative_heading(read, stretch.stop - stretch.start, fs, start)
    if found.anchored:
        for begin in range(0, stretch.stop - stretch.start, rows):
            part = slice(begin, min(begin + rows, stretch.stop - stretch.start))
            at = slice(stretch.start + part.start, stretch.start + part.stop)
            quats["forearm"].write(at.start, turned_forearm(quats["forearm"].read(at),
                                                            found.angle(part)))
    return found


def _stretch_end(windows, stretch: int) -> int:
    """The last row (exclusive) of a stretch's windows."""
    return max(w.context.stop for w in windows if w.stretch == stretch)


def _segment_pass(stored, windows, quat_stores, lean, method, mode, lengths, start,
                  hinge, segments, equations, bar, fit_axes=True, targets=None,
                  axes_prior=None, turns=None):
    """Pass 2: per window, the segment orientations (heading-corrected: ``hinge`` the
    stretches the hinge correction runs on, ``turns`` the forearm's relative heading already
    applied to the stored orientations, by stretch) and the shoulder smoother's inputs and
    normal equations for the window's rows; returns the calibration, the thorax frame and
    the equations' blocks per stretch."""
    turns = turns or {}
    fs, source = stored.fs, stored.source
    settings = shoulder.ShoulderSettings()
    calib = thorax = reference = None
    blocks: dict[int, list[shoulder_blocks.PathBlock]] = {}
    rhythms: dict[int, shoulder.RhythmSums] = {}
    origin = None
    # the smoother's rows: every step-th row of a stretch (contexts start on them)
    step = smoother_rate.smoother_step(fs)
    for window in windows:
        ctx = window.context
        arrays = stored.arrays(ctx)
        quats = {name: store.read(ctx) for name, store in quat_stores.items()}
        at_start = ctx.start == 0
        if calib is None:  # the first stretch's start, as whole-recording tracking has it
            first = windows[0].context.start
            span = slice(first, min(first + int(round(elbow_axes.FIT_DURATION * fs)),
                                    _stretch_end(windows, windows[0].stretch)))
            calib = whole.first_calibration(
                method, {name: store.read(span) for name, store in quat_stores.items()}, fs,
                start, source, fit_axes=fit_axes, lean=lean, axes_prior=axes_prior,
                arrays=stored.arrays(span), upper_arm_length=lengths[0])
        upper, fore = calibration.segments(quats["upper_arm"], quats["forearm"], calib)
        heading = np.zeros(len(upper))
        if (window.stretch in hinge and method == "armtrack"
                and whole.hinge_axis_known(calib)):
            fore, heading = calibration.hinge_heading_correction(upper, fore, fs)
        if window.stretch in turns:  # already turned in the store: said in the heading
            stretch, found = turns[window.stretch]
            heading = heading + found.angle(slice(ctx.start - stretch.start,
                                                  ctx.stop - stretch.start))
        if thorax is None:
            thorax = kinematics.thorax_frame(upper[:start])
        core = slice(window.core.start - ctx.start, window.core.stop - ctx.start)
        weight = np.full(len(upper), np.nan)
        rest = np.zeros(len(upper), dtype=bool)
        if mode == "estimate":
            shoulder_start = start if at_start else 0
            (acc_u, gyr_u, _), (acc_f, gyr_f, _) = arrays["upper_arm"], arrays["forearm"]
            # the start window's gravity, biases and noise floors hold for its whole stretch
            carried = reference if window.stretch == 0 and not at_start else None
            motion = shoulder.smoother_motion(quats["upper_arm"], quats["forearm"], acc_u,
                                              acc_f, gyr_u, gyr_f, fs, shoulder_start,
                                              settings, reference=carried)
            arm = shoulder.at_smoother_rate(shoulder.ArmSignals(
                quats["upper_arm"], quats["forearm"], upper, fore, acc_u, acc_f, gyr_u, gyr_f,
                fs, lengths[0], lengths[1], shoulder_start), motion)
            parts = shoulder.shoulder_acceleration(arm, settings=settings, motion=motion)
            if at_start:
                reference = parts.reference
            if origin is None:
                origin = shoulder.rhythm_origin(upper, shoulder_start)
            weight = smoother_rate.at_recording_rate(parts.weight, step, len(upper))
            rest = smoother_rate.at_recording_rate(parts.rest, step, len(upper))
            small_ctx, small_core = smoother_slice(ctx, step), smoother_slice(window.core, step)
            own = slice(small_core.start - small_ctx.start, small_core.stop - small_ctx.start)
            target, target_weight = shoulder.band_target(parts.acceleration, parts.weight,
                                                         arm.fs, settings)
            rhythms[window.stretch] = rhythms.get(
                window.stretch, shoulder.RhythmSums.zero()) + shoulder.rhythm_sums(
                parts.acceleration, parts.weight, kinematics.segment_axis(arm.upper_segment),
                arm.fs, settings, own, band=(target, target_weight))
            targets.write(small_core.start, np.column_stack([target[own],
                                                             target_weight[own]]))
            rows, block = shoulder_blocks.block_equations(parts.acceleration, parts.weight,
                                                          parts.rest, arm.fs, settings,
                                                          small_ctx, small_core)
            equations.write(small_core.start, rows)
            blocks.setdefault(window.stretch, []).append(block)
        segments.write(window.core.start, np.column_stack([
            upper[core], fore[core], heading[core], weight[core], rest[core]]))
        bar.update()
    return calib, thorax, ShoulderEquations(blocks, rhythms, origin)


def smoother_slice(rows: slice, step: int) -> slice:
    """The smoother's rows (:mod:`~armtrack.tracking.smoother_rate`) of recording
    ``rows`` starting on one of them: stretch row ``S + j step`` is smoother row
    ``(S + j step) // step``, so each stretch's smoother rows run on from its first."""
    first = rows.start // step
    return slice(first, first + smoother_rate.smoother_rows(rows.stop - rows.start, step))


@dataclass
class ShoulderEquations:
    """What the segment pass gathers for the shoulder smoother, per stretch.

    Attributes
    ----------
    blocks : dict of int to list of PathBlock
        The normal equations' blocks (their rows in the equations store: the smoother's
        rows, :func:`smoother_slice`).
    rhythms : dict of int to RhythmSums
        The shoulder rhythm's fit.
    origin : ndarray (3,) or None
        The upper arm's axis in the static start, world frame.
    """

    blocks: dict
    rhythms: dict
    origin: np.ndarray | None


def _shoulder_paths(stored, stretches, equations_of: ShoulderEquations, equations, segments,
                    targets, start, path, directory):
    """Pass 3: each stretch's shoulder path, solved block by block (with the prior about
    the stretch's shoulder rhythm where it is used); a path leaving
    :data:`~armtrack.tracking.shoulder.MAX_PLAUSIBLE_EXCURSION` is solved again with the
    tight prior, as whole-recording tracking does."""
    settings = shoulder.ShoulderSettings()
    blocks = equations_of.blocks
    step = smoother_rate.smoother_step(stored.fs)
    fits = []
    for index in sorted(blocks):
        pinned = smoother_rate.start_rows(start, step) if index == 0 else 0
        rhythm = equations_of.rhythms[index].solve(settings)
        prior = None
        if rhythm.used:
            first = stretches[index].start

            def prior(rows, rhythm=rhythm, first=first):
                # smoother rows back to the stretch's recording rows they were taken at
                begin = first + (rows.start - first // step) * step
                upper = segments.read(slice(begin, begin + (rows.stop - rows.start - 1) * step
                                            + 1))[::step, 0:4]
                return shoulder.rhythm_prior(upper, equations_of.origin, rhythm)
        shoulder_blocks.solve_blocks(blocks[index], equations, pinned, settings, path,
                                     directory, prior)
        peak = 0.0
        for block in blocks[index]:
            values = path.read(block.rows)
            peak = max(peak, float(np.nanmax(np.linalg.norm(values, axis=1), initial=0.0)))
        held = peak > shoulder.MAX_PLAUSIBLE_EXCURSION
        if held:
            warnings.warn(shoulder.implausible_message(stored.source, peak), ArmtrackWarning,
                          stacklevel=4)
            shoulder_blocks.solve_blocks(blocks[index], equations, pinned,
                                         shoulder.tight_settings(settings), path, directory,
                                         prior)
        fit = _hold_if_unexplained(blocks[index], equations_of.rhythms[index].energy, path,
                                   targets, stored.fs / step, settings)
        fits.append(shoulder.ShoulderFit(rhythm, fit, fit < settings.path_min_fit, held))
    return fits


def _path_rows(path: RowStore, rows: slice, stretch: slice, fs: float) -> np.ndarray:
    """The shoulder path (K, 3), m, at recording ``rows`` of a window (starting on a
    smoother row) of ``stretch``, from the path's smoother rows."""
    step = smoother_rate.smoother_step(fs)
    if step == 1:
        return path.read(rows)
    small = smoother_slice(rows, step)
    last = smoother_slice(stretch, step).stop
    values = path.read(slice(small.start, min(small.stop + 1, last)))
    return smoother_rate.at_recording_rows(values, step, np.arange(rows.stop - rows.start))


def _hold_if_unexplained(blocks, energy, path, targets, fs, settings) -> float:
    """A stretch's path that explains too little of the shoulder's acceleration is set to
    0, as :func:`~armtrack.tracking.shoulder.estimate_shoulder` does: the misfit is summed
    block by block, each read with the band-pass's reach of context."""
    first, last = blocks[0].rows.start, blocks[-1].rows.stop
    reach = shoulder.band_reach(fs, settings)
    misfit = 0.0
    for block in blocks:
        context = slice(max(first, block.rows.start - reach), min(last, block.rows.stop + reach))
        inner = slice(block.rows.start - context.start, block.rows.stop - context.start)
        values = targets.read(block.rows)
        misfit += shoulder.path_misfit(path.read(context), values[:, 0:3], values[:, 3], fs,
                                       settings, inner)
    fit = shoulder.path_fit(misfit, energy)
    if fit < settings.path_min_fit:
        for block in blocks:
            path.write(block.rows.start, np.zeros((block.rows.stop - block.rows.start, 3)))
    return fit


def _track_pass(stored, stretches, windows, quat_stores, lean, method, mode, lengths, start,
                hinge, bar, directory=None, fit_axes=True, axes_prior=None, headings=None,
                gyro_bias=None):
    """Passes 2-4 (module docstring): yields each window's rows, and NaN rows for long
    gaps; ``gyro_bias`` as :attr:`~armtrack.tracking.pipeline.TrackInfo.gyro_bias`."""
    fs = stored.fs
    interpolated = np.zeros(stored.samples, dtype=bool)
    for report in stored.reports.values():
        interpolated |= report.filled
    long_gaps = [g for r in stored.reports.values() for g in r.long_gaps]
    segments = RowStore(11, directory)
    equations = path = targets = None
    fits = []
    try:
        if mode == "estimate":
            equations, path = RowStore(6, directory), RowStore(3, directory)
            targets = RowStore(4, directory)
        headings = headings or {}
        calib, thorax, shoulder_equations = _segment_pass(
            stored, windows, quat_stores, lean, method, mode, lengths, start,
            hinge, segments, equations, bar, fit_axes, targets, axes_prior,
            {k: (stretches[k], found) for k, found in headings.items() if found.anchored})
        # the samples and orientations are done with: free their disk
        stored.store.close()
        for store in quat_stores.values():
            store.close()
        if mode == "estimate":
            fits = _shoulder_paths(stored, stretches, shoulder_equations, equations,
                                   segments, targets, start, path, directory)
            for store in (equations, targets):
                store.close()
            equations = targets = None
        written = 0
        info = None
        for window in windows:
            values = segments.read(window.core)
            upper, fore = values[:, 0:4], values[:, 4:8]
            shoulder_path = (_path_rows(path, window.core, stretches[window.stretch], fs)
                             if path is not None else np.zeros((len(upper), 3)))
            info = whole.TrackInfo(
                method=method, shoulder=mode, upper_arm_roll=float(calib.upper_arm_roll),
                forearm_roll=float(calib.forearm_roll), roll_source=calib.roll_source,
                start_samples=start, heading_correction=values[:, 8],
                shoulder_weight=values[:, 9], shoulder_rest=values[:, 10] > 0,
                shoulder_fits=fits, long_gaps_s=long_gaps,
                rate_timing=stored.rate_timing, increments=stored.increments,
                elbow_axes=calib.axes, upper_arm_lever=calib.upper_arm_lever,
                relative_headings=[headings[k] for k in sorted(headings)],
                gyro_bias=gyro_bias or {})
            if window.core.start > written:
                yield _gap_result(slice(written, window.core.start), fs, info)
            elbow, wrist = kinematics.joint_positions(upper, fore, lengths[0], lengths[1],
                                                      shoulder_path)
            angles = kinematics.JointAngles.of(upper, fore, thorax)
            yield whole.TrackResult(
                time=np.arange(window.core.start, window.core.stop) / fs, wrist=wrist,
                elbow=elbow, shoulder=shoulder_path, elbow_flexion=angles.elbow_flexion,
                forearm_rotation=angles.forearm_rotation, shoulder_angles=angles.shoulder,
                upper_arm=upper, forearm=fore, interpolated=interpolated[window.core],
                info=info)
            written = window.core.stop
        if written < stored.samples:
            yield _gap_result(slice(written, stored.samples), fs, info)
    finally:
        for store in (segments, equations, path, targets):
            if store is not None:
                store.close()



@dataclass
class OrientationRows:
    """Consecutive rows of one sensor's orientation.

    Attributes
    ----------
    time : ndarray (M,)
        s.
    quat : ndarray (M, 4)
        ``world_from_sensor`` (NaN inside long gaps).
    """

    time: np.ndarray
    quat: np.ndarray


#: orientation methods that run chunk by chunk
ORIENTATION_METHODS = ("vqf", "vqf6d")


def orientation_rows(chunks: Iterable[bids.Recording], point: str, method: str = "vqf", *,
                     rate_timing: str | None = None, increments: str | None = None,
                     rows: int = 65_536, progress: bool = False,
                     directory=None) -> Iterator[OrientationRows]:
    """One sensor's offline VQF orientation through a long recording, in bounded memory.

    Parameters
    ----------
    chunks : iterable of bids.Recording
        The recording's consecutive chunks (:func:`armtrack.io.bids.iter_motion`).
    point : str
        The sensor's tracked point.
    method : {"vqf", "vqf6d"}
        As :func:`armtrack.tracking.orientation.estimate_orientation`; equal to it on a
        recording without long gaps (each gap-free stretch is filtered on its own).
    rate_timing, increments : str, optional
        As :func:`armtrack.tracking.pipeline.track`.
    rows : int
        Rows per yielded block.

    Yields
    ------
    OrientationRows
    """
    if method not in ORIENTATION_METHODS:
        raise ArmtrackError(None, f"orientation method {method} runs on the whole "
                            f"recording; chunk by chunk: {', '.join(ORIENTATION_METHODS)}")
    stored = store_recording(chunks, points=(point,), increments=increments,
                             rate_timing=rate_timing, directory=directory)
    quats = None
    try:
        stretches = whole.gap_free_stretches([stored.reports[point]], stored.samples,
                                             stored.fs, stored.source, warn=False)
        with _progress(len(stretches), progress, "orientation") as bar:
            quats = stretch_orientations(stored, stretches, stored.rate_timing == "instant",
                                         directory, bar, magnetometer=method == "vqf")[point]
        for begin in range(0, stored.samples, rows):
            part = slice(begin, min(begin + rows, stored.samples))
            quat = np.full((part.stop - part.start, 4), np.nan)
            for stretch in stretches:
                inside = slice(max(part.start, stretch.start), min(part.stop, stretch.stop))
                if inside.start < inside.stop:
                    quat[inside.start - begin:inside.stop - begin] = quats.read(inside)
            yield OrientationRows(np.arange(part.start, part.stop) / stored.fs, quat)
    finally:
        stored.store.close()
        if quats is not None:
            quats.close()
