"""Validation of long recordings in bounded memory: the same tables as
:func:`armtrack.validation.validate.validate`, with neither recording held whole.

The track table and the optical markers are read a block at a time into temporary files
(:class:`armtrack.core.row_store.RowStore`, one per series) and every step works on
windows of them or on a single series at a time:

- the joint-centre model (trunk frame, the upper-arm wand's direction, the functional
  centre) from sums over the blocks, then the centres and angles block by block, each
  block handed the last defined flexion axis of the one before
  (:func:`armtrack.validation.joint_centres.centres_of`);
- the lag from the two recordings' elbow flexion read a block at a time
  (:func:`armtrack.validation.sync.estimate_lag_in_blocks`), or their wrist speeds
  computed in windows;
- the reference on the IMU clock in windows
  (:func:`armtrack.validation.sync.on_imu_clock_in_windows`);
- the rigid transform from sums (:class:`armtrack.core.geometry.RigidSums`);
- the principal directions that cut the cycles from sums;
- the statistics one axis or angle at a time: means, spreads and correlations from sums,
  Wilcoxon's test from the compared differences (:mod:`armtrack.validation.streamed_stats`),
  the cycles' statistics in batches of cycles.

What stays in memory grows with the recording only by a few series of one value per
sample (one compared series' differences, the signal that cuts the cycles, the rows'
validity); the figures get every ``sync["figure_step"]``-th sample.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from armtrack.core import cycles as cycle_cutting
from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.core.geometry import RigidSums
from armtrack.core.row_store import RowStore, row_blocks
from armtrack.core.steps import StepCounts
from armtrack.io.track_table import JOINTS
from armtrack.validation import agreement as agr
from armtrack.validation import joint_centres as jc
from armtrack.validation import ranges, stats, sync
from armtrack.validation import streamed_stats as streamed
from armtrack.validation import validate as whole

#: s of optical frames per window (and of IMU samples per window at their rate)
WINDOW_DURATION = 300.0
#: recordings longer than this (s of optical frames) are validated in windows by the CLI
WHOLE_RECORDING_DURATION = 75 * 60.0
#: rows of the track table and frames of the optical file read at a time
READ_ROWS = 65_536
#: samples the figures are drawn from, at most
FIGURE_SAMPLES = 200_000
#: rows of cycles (or windows) whose statistics are computed together: the cycles of one
#: length in a batch go through scipy's tests at once (per-call costs dominate otherwise)
UNIT_BATCH_ROWS = 1 << 20
#: s either side of a window the wrist speed's filter is given
SPEED_MARGIN = 10.0
AXES = "xyz"


@dataclass
class SeriesStore:
    """Named series of one value per sample in temporary files, written in order by blocks
    and read by row range or whole."""

    directory: str | None = None
    stores: dict = field(default_factory=dict)
    lengths: dict = field(default_factory=dict)

    def append(self, name: str, values: np.ndarray) -> None:
        store = self.stores.get(name)
        if store is None:
            store = self.stores[name] = RowStore(1, self.directory)
            self.lengths[name] = 0
        store.write(self.lengths[name], np.asarray(values, dtype=float).reshape(-1, 1))
        self.lengths[name] += len(values)

    def put(self, name: str, first: int, values: np.ndarray) -> None:
        """Overwrite rows from ``first`` (written before)."""
        self.stores[name].write(first, np.asarray(values, dtype=float).reshape(-1, 1))

    def read(self, name: str, rows: slice | None = None) -> np.ndarray:
        rows = rows or slice(0, self.lengths[name])
        return self.stores[name].read(rows)[:, 0]

    def read_columns(self, names: list[str], rows: slice | None = None) -> np.ndarray:
        return np.column_stack([self.read(n, rows) for n in names])

    def close(self) -> None:
        for store in self.stores.values():
            store.close()
        self.stores.clear()


def _columns(joint: str, prefix: str = "") -> list[str]:
    return [f"{prefix}{joint}_{a}" for a in AXES]


def validate_in_windows(tracked_path, reference_path, *, direct: dict | None = None,
                        labels: dict | None = None, test: str | None = None,
                        shoulder_centre: str = "acromion", max_lag: float = 3.0,
                        periodic: bool = True, side: str | None = None,
                        window: float = WINDOW_DURATION, progress: bool = False,
                        directory=None) -> whole.Validation:
    """:func:`armtrack.validation.validate.validate` of a track table and an optical file
    too long to hold, read ``window`` s at a time.

    Parameters
    ----------
    tracked_path : str or Path
        An ``armtrack track`` TSV (:func:`armtrack.io.track_table.iter_track_table`).
    reference_path : str or Path
        The optical markers (any format :func:`armtrack.io.markers.iter_markers` reads),
        read a block of frames at a time, only the markers of the joint-centre model.
    direct, labels, test, shoulder_centre, max_lag, periodic, side
        As :func:`~armtrack.validation.validate.validate`.
    window : float
        s of frames per window (at least 10).
    progress : bool
        A progress bar (tqdm) over the reading of the optical file.
    directory : str or Path, optional
        Where the temporary files go (the system's temporary folder by default).

    Returns
    -------
    Validation
        The tables :func:`~armtrack.validation.validate.validate` gives of the whole, to
        rounding; ``time``, ``tracked`` and ``reference`` every ``sync["figure_step"]``-th
        sample (for the figures).
    """
    from armtrack.io.bids import parse_entities

    if window < 10:
        raise ArmtrackError(None, f"window {window:g} s: give at least 10 s")
    store = SeriesStore(directory)
    try:
        tracked = _store_tracked(Path(tracked_path), store)
        reference = _store_markers(Path(reference_path), store, direct, labels, progress)
        source = reference.source
        test = test or parse_entities(str(tracked_path)).get("task") or \
            parse_entities(source).get("task") or "test"
        side = side or tracked.side or "right"
        optical = _optical_centres(store, reference, direct, labels, shoulder_centre, side,
                                   window)
        return _compare(store, tracked, optical, test, source, max_lag, periodic, window)
    finally:
        store.close()


@dataclass
class _Tracked:
    n: int
    fs: float
    side: str | None
    angles: list


def _store_tracked(path: Path, store: SeriesStore) -> _Tracked:
    """The track table's time, positions and angles into ``store`` (``time``,
    ``wrist_x``..., ``elbow_flexion``, ``forearm_rotation``; rad)."""
    from armtrack.io.track_table import iter_track_table

    side, angles, steps, n = None, [], StepCounts(), 0
    for arm in iter_track_table(path, READ_ROWS):
        store.append("time", arm.time)
        steps.add(arm.time)  # the rate without reading the time column back whole
        n += len(arm.time)
        for joint in JOINTS:
            for k, name in enumerate(_columns(joint)):
                store.append(name, getattr(arm, joint)[:, k])
        angles = [a for a in whole.ANGLES if getattr(arm, a) is not None]
        for name in angles:
            store.append(name, getattr(arm, name))
        side = arm.side
    return _Tracked(n, float(1.0 / steps.median()), side, angles)


@dataclass
class _Markers:
    n: int
    fs: float
    source: str
    labels: list


def _store_markers(path: Path, store: SeriesStore, direct, labels, progress: bool
                   ) -> _Markers:
    """The markers validation reads into ``store`` (``marker:LABEL_x``...)."""
    import sys

    from tqdm import tqdm

    from armtrack.io.markers import iter_markers, marker_frame_count

    wanted = jc.marker_labels(labels, direct)
    # the frames counted only for a bar that can show (a BIDS-Motion file is read through
    # once more to count them)
    terminal = progress and sys.stderr.isatty()
    expected = (marker_frame_count(path) or 0) if terminal else 0
    chunks = iter_markers(path, READ_ROWS, wanted)
    show = terminal and expected > READ_ROWS
    n, fs, source, kept = 0, None, str(path), []
    with tqdm(total=expected, desc="reading markers", unit="frame", disable=not show,
              mininterval=0.5) as bar:
        for table in chunks:
            fs, source, kept = table.sampling_frequency, table.source or str(path), table.labels
            for label, values in table.positions.items():
                for k, name in enumerate(_columns(label, "marker:")):
                    store.append(name, values[:, k])
            n += table.n_frames
            bar.update(table.n_frames)
    if fs is None or n == 0:
        raise ArmtrackError(path, "no samples (empty file)")
    return _Markers(n, fs, source, kept)  # the readers kept only the wanted markers


def _marker_block(store: SeriesStore, markers: _Markers, rows: slice) -> jc.MarkerBlock:
    return jc.MarkerBlock({label: store.read_columns(_columns(label, "marker:"), rows)
                           for label in markers.labels}, markers.source)


@dataclass
class _Optical:
    n: int
    fs: float
    angles: list
    method: dict
    valid: dict  # joint -> (n,) bool, all three coordinates finite


def _optical_centres(store: SeriesStore, markers: _Markers, direct, labels, shoulder_centre,
                     side, window: float) -> _Optical:
    """Joint centres (``optical:wrist_x``...) and angles (``optical:elbow_flexion``...) at
    the optical rate into ``store``, a window at a time."""
    rows = max(int(window * markers.fs), int(whole.START_SECONDS * markers.fs) + 1)
    start = int(whole.START_SECONDS * markers.fs)
    valid = {j: np.zeros(markers.n, dtype=bool) for j in JOINTS}
    angles: list = []
    if direct:
        jc.check_direct(direct, markers.source)
        offset = 0.0
        for part in row_blocks(markers.n, rows):
            block = _marker_block(store, markers, part)
            centres = jc.JointCentres(*(jc.direct_centre(direct[joint], block.need)
                                        for joint in JOINTS))
            raw = jc.direct_raw_angles(block.need, centres, direct, side)
            if part.start == 0:  # the first window holds the start (rows >= start)
                offset = jc.rotation_offset(raw, start)
            finished = jc.finish_marker_angles(raw, offset, side)
            for joint in JOINTS:
                _put_joint(store, valid, joint, part, getattr(centres, joint))
            for name, values in finished.items():
                store.append(f"optical:{name}", values)
            angles = list(finished)
        return _Optical(markers.n, markers.fs, angles, {"direct": dict(direct)}, valid)
    labels = {**jc.DEFAULT_LABELS, **(labels or {})}
    model = jc.fit_centre_model(
        lambda: (_marker_block(store, markers, part) for part in row_blocks(markers.n, rows)),
        labels, shoulder=shoulder_centre, start=start, side=side)
    carry, offset, first = None, 0.0, 0
    size = rows
    while first < markers.n:
        part = slice(first, min(first + size, markers.n))
        block = _marker_block(store, markers, part)
        centres, handed = jc.centres_of(block, model, carry)
        if first == 0 and part.stop < markers.n and any(a is None for a in handed):
            size *= 2  # no axis defined yet: the first window grows until it defines one
            continue
        raw = jc.raw_marker_angles(block, centres, labels)
        if first == 0:
            offset = jc.rotation_offset(raw, start)
        finished = jc.finish_marker_angles(raw, offset, side)
        for joint in JOINTS:
            _put_joint(store, valid, joint, part, getattr(centres, joint))
        for name, values in finished.items():
            store.append(f"optical:{name}", values)
        angles = list(finished)
        carry, first, size = handed, part.stop, rows
    return _Optical(markers.n, markers.fs, angles, model.method(), valid)


def _put_joint(store, valid, joint, part, values) -> None:
    for k, name in enumerate(_columns(joint, "optical:")):
        store.append(name, values[:, k])
    valid[joint][part] = np.all(np.isfinite(values), axis=1)


def _speed_in_windows(read, n: int, fs: float, cutoff: float, rows: int) -> np.ndarray:
    """The low-passed speed (N,) of a path read ``rows`` samples at a time (each window
    filtered with :data:`SPEED_MARGIN` s either side; gaps filled within them)."""
    margin = int(SPEED_MARGIN * fs)
    speed = np.empty(n)
    for part in row_blocks(n, rows):
        lo, hi = max(0, part.start - margin), min(n, part.stop + margin)
        path = read(slice(lo, hi))
        if not np.all(np.isfinite(path), axis=1).any():
            speed[part] = np.nan
            continue
        speed[part] = whole.path_speed(path, fs, cutoff)[part.start - lo:part.stop - lo]
    return speed


def _lag(store: SeriesStore, tracked: _Tracked, optical: _Optical, source: str,
         max_lag: float, rows: int):
    """The clock offset from one series of each recording (see ``validate._sync_signal``),
    read a block at a time (:func:`armtrack.validation.sync.estimate_lag_in_blocks`)."""
    if "elbow_flexion" in tracked.angles and "elbow_flexion" in optical.angles:
        low, high = np.inf, -np.inf
        for part in row_blocks(tracked.n, rows):
            flexion = store.read("elbow_flexion", part)
            if np.isfinite(flexion).any():
                low, high = min(low, np.nanmin(flexion)), max(high, np.nanmax(flexion))
        if high - low > np.deg2rad(10):
            lag = sync.estimate_lag_in_blocks(
                lambda r: store.read("elbow_flexion", r), tracked.n, tracked.fs,
                lambda r: store.read("optical:elbow_flexion", r), optical.n, optical.fs,
                max_lag=max_lag, source=source)
            return "elbow_flexion", lag
    cutoff = tracked.fs / 2.5
    imu = _speed_in_windows(lambda r: store.read_columns(_columns("wrist"), r), tracked.n,
                            tracked.fs, cutoff, rows)
    marker = _speed_in_windows(lambda r: store.read_columns(_columns("wrist", "optical:"), r),
                               optical.n, optical.fs, cutoff, int(rows * optical.fs
                                                                  / tracked.fs))
    return "wrist_speed", sync.estimate_lag(imu, tracked.fs, marker, optical.fs,
                                            max_lag=max_lag, source=source)


def _compare(store: SeriesStore, tracked: _Tracked, optical: _Optical, test: str,
             source: str, max_lag: float, periodic: bool, window: float) -> whole.Validation:
    fs, n = tracked.fs, tracked.n
    rows = max(int(window * fs), 1)
    name, lag = _lag(store, tracked, optical, source, max_lag, rows)
    if optical.n / optical.fs < (n / fs) + lag.seconds - 1e-9:
        warnings.warn(f"{source}: the reference ends before the IMU recording "
                      f"({optical.n / optical.fs:.2f} s of optical data, "
                      f"IMU needs {(n / fs) + lag.seconds:.2f} s); only the overlap is "
                      "compared", ArmtrackWarning, stacklevel=3)
    # the reference on the IMU clock (``reference:...``)
    for joint in JOINTS:
        names = _columns(joint, "optical:")
        for _, values in sync.on_imu_clock_in_windows(
                lambda r, names=names: store.read_columns(names, r), optical.valid[joint],
                optical.fs, lag.seconds, fs, n, rows):
            for k, column in enumerate(_columns(joint, "reference:")):
                store.append(column, values[:, k])
    angle_names = [a for a in whole.ANGLES if a in optical.angles]
    for angle in angle_names:
        valid = np.zeros(optical.n, dtype=bool)
        for part in row_blocks(optical.n, rows):
            valid[part] = np.isfinite(store.read(f"optical:{angle}", part))
        for _, values in sync.on_imu_clock_in_windows(
                lambda r, angle=angle: store.read(f"optical:{angle}", r)[:, None], valid,
                optical.fs, lag.seconds, fs, n, rows):
            store.append(f"reference:{angle}", np.rad2deg(values[:, 0]))
    # the rows compared: every reference joint there; the transform from their sums
    valid = np.ones(n, dtype=bool)
    for part in row_blocks(n, rows):
        for joint in JOINTS:
            ref = store.read_columns(_columns(joint, "reference:"), part)
            valid[part] &= np.all(np.isfinite(ref), axis=1)
    if valid.sum() < 10:
        raise ArmtrackError(source, "no overlap between the recordings after synchronisation")
    sums = RigidSums()
    for part in row_blocks(n, rows):
        for joint in JOINTS:
            keep = valid[part]
            sums.add(store.read_columns(_columns(joint, "reference:"), part)[keep],
                     store.read_columns(_columns(joint), part)[keep])
    rotation, translation = sums.transform()
    for part in row_blocks(n, rows):
        for joint in JOINTS:
            names = _columns(joint, "reference:")
            moved = store.read_columns(names, part) @ rotation.T + translation
            for k, column in enumerate(names):
                store.put(column, part.start, moved[:, k])
    for angle in angle_names:  # the tracker's angles in deg, as the reference's
        for part in row_blocks(n, rows):
            store.put(angle, part.start, np.rad2deg(store.read(angle, part)))

    driver, cycles = (None, [])
    if periodic:
        driver, cycles = cycle_cutting.choose_cycles(
            _cycle_candidates(store, valid, angle_names, n, rows, int(whole.START_SECONDS * fs)),
            fs, _returns_to_start(store, valid, n, rows))
    tables = _statistics(store, test, angle_names, cycles, fs, n, rows)
    step = max(1, -(-n // FIGURE_SAMPLES))
    tracked_shown = {j: _every(store, _columns(j), step, n, rows) for j in JOINTS}
    tracked_shown.update({a: _every(store, [a], step, n, rows)[:, 0] for a in angle_names})
    reference_shown = {j: _every(store, _columns(j, "reference:"), step, n, rows)
                       for j in JOINTS}
    reference_shown.update({a: _every(store, [f"reference:{a}"], step, n, rows)[:, 0]
                            for a in angle_names})
    return whole.Validation(
        test=test, time=_every(store, ["time"], step, n, rows)[:, 0], tracked=tracked_shown,
        reference=reference_shown, **tables,
        sync={"lag_s": lag.seconds, "correlation": lag.correlation, "signal": name,
              "rotation_imu_from_reference": rotation.tolist(),
              "translation_imu_from_reference_m": translation.tolist(),
              "samples_compared": int(valid.sum()), "cycles": len(cycles),
              "cycle_signal": driver, "joint_centres": optical.method, "reference": source,
              "windows_s": window, "figure_step": step},
        lag=lag)


def _every(store: SeriesStore, names: list[str], step: int, n: int, rows: int) -> np.ndarray:
    """Every ``step``-th row (M, len(names)) of the series, read a block at a time."""
    rows = max(step, rows // step * step)  # blocks start on a shown row
    return np.vstack([store.read_columns(names, part)[::step] for part in row_blocks(n, rows)])


def _principal_direction(store: SeriesStore, rows_of, n: int, rows: int, component: int):
    """The mean (3,) and principal direction number ``component`` (3,) of the reference
    wrist over the rows ``rows_of(part)`` (bool) selects, from sums (as
    :func:`armtrack.core.cycles.principal_signal`: the nanmean of each coordinate, the
    direction from the rows with all three)."""
    average = streamed.NanMean()
    names = _columns("wrist", "reference:")
    for part in row_blocks(n, rows):
        average.add(store.read_columns(names, part)[rows_of(part)])
    mean = average.mean()
    scatter = np.zeros((3, 3))
    for part in row_blocks(n, rows):
        path = store.read_columns(names, part)[rows_of(part)] - mean
        path = path[np.all(np.isfinite(path), axis=1)]
        scatter += path.T @ path
    _, vectors = np.linalg.eigh(scatter)  # ascending: the largest variance last
    return mean, cycle_cutting.signed_direction(vectors[:, 2 - component])


def _projection(store: SeriesStore, valid: np.ndarray, mean, direction, n: int, rows: int,
                span: slice | None = None) -> np.ndarray:
    signal = np.full(n, np.nan)
    names = _columns("wrist", "reference:")
    for part in row_blocks(n, rows):
        path = np.where(valid[part, None], store.read_columns(names, part), np.nan)
        signal[part] = (path - mean) @ direction
    if span is not None:
        signal[:span.start] = np.nan
        signal[span.stop:] = np.nan
    return signal


def _cycle_candidates(store: SeriesStore, valid: np.ndarray, angle_names: list, n: int,
                      rows: int, start: int):
    """:func:`armtrack.core.cycles.movement_cycles`'s candidates, one series at a time."""
    def everywhere(part):
        return valid[part]

    mean, direction = _principal_direction(store, everywhere, n, rows, 0)
    yield "wrist", _projection(store, valid, mean, direction, n, rows), \
        cycle_cutting.CYCLE_POSITION_RANGE
    span = _active_span(store, valid, n, rows, start)
    if span is not None:
        for component in (0, 1):
            def inside(part, span=span):
                index = np.arange(part.start, part.stop)
                return valid[part] & (index >= span.start) & (index < span.stop)
            mean, direction = _principal_direction(store, inside, n, rows, component)
            yield (f"wrist, working part, direction {component + 1}",
                   _projection(store, valid, mean, direction, n, rows, span),
                   cycle_cutting.CYCLE_POSITION_RANGE)
    for key in cycle_cutting.CYCLE_ANGLES:
        if key in angle_names:
            yield key, store.read(f"reference:{key}"), cycle_cutting.CYCLE_ANGLE_RANGE


def _returns_to_start(store: SeriesStore, valid: np.ndarray, n: int, rows: int):
    """:func:`armtrack.core.cycles.returns_to_start` of the (valid) reference wrist, read
    a block of rows at a time: a function of the cycles."""
    names = _columns("wrist", "reference:")

    def returns(cycles: list) -> bool:
        bounds = cycle_cutting.cycle_boundaries(cycles, n)
        starts, end = bounds[:-1], cycles[-1].stop
        points = np.full((len(bounds), 3), np.nan)
        excursions = np.zeros(len(cycles))
        for part in row_blocks(n, rows):
            path = np.where(valid[part, None], store.read_columns(names, part), np.nan)
            here = (bounds >= part.start) & (bounds < part.stop)
            points[here] = path[bounds[here] - part.start]  # a cycle's start before its rows
            index = np.arange(part.start, part.stop)
            owner = np.searchsorted(starts, index, side="right") - 1
            inside = (owner >= 0) & (index < end)
            distance = np.linalg.norm(path[inside] - points[owner[inside]], axis=1)
            known = np.isfinite(distance)
            np.maximum.at(excursions, owner[inside][known], distance[known])
        return cycle_cutting.returned(points, excursions)

    return returns


def _active_span(store: SeriesStore, valid: np.ndarray, n: int, rows: int, start: int):
    """:func:`armtrack.core.cycles.active_span` of the (valid) reference wrist."""
    names = _columns("wrist", "reference:")
    head = np.where(valid[:max(1, start), None],
                    store.read_columns(names, slice(0, min(n, max(1, start)))), np.nan)
    head = head[np.all(np.isfinite(head), axis=1)]
    if not len(head):
        return None
    centre = head.mean(axis=0)
    distance = np.empty(n)
    for part in row_blocks(n, rows):
        path = np.where(valid[part, None], store.read_columns(names, part), np.nan)
        distance[part] = np.linalg.norm(path - centre, axis=1)
    if not np.isfinite(distance).any() or np.nanmax(distance) == 0:
        return None
    far = np.flatnonzero(distance > 0.5 * np.nanmax(distance))
    return slice(int(far[0]), int(far[-1]) + 1) if len(far) >= 3 else None


def _unit_batches(units: list[slice], rows: int) -> list[tuple[slice, list[slice]]]:
    """Consecutive units (cycles or windows) in batches spanning about ``rows`` rows: each
    batch's rows and its units counted from their start."""
    batches, first = [], 0
    while first < len(units):
        last = first + 1
        while last < len(units) and units[last].stop - units[first].start <= rows:
            last += 1
        span = slice(units[first].start, units[last - 1].stop)
        batches.append((span, [slice(u.start - span.start, u.stop - span.start)
                               for u in units[first:last]]))
        first = last
    return batches


@dataclass
class _SeriesStatistics:
    row: dict  # stats.STAT_COLUMNS of the pairs compared (the joint's rows)
    bias: float
    sd: float
    cycles: pd.DataFrame | None
    agreement: dict
    unit_means: np.ndarray


def _series_statistics(store: SeriesStore, name: str, reference_name: str,
                       compared: np.ndarray | None, cycles: list, units: list, n: int,
                       rows: int) -> _SeriesStatistics:
    """The statistics of one compared series, read a block at a time: over the rows
    ``compared`` keeps (a joint's rows with all three coordinates on both sides; every
    finite pair where None) the paper's row, Bland-Altman and the cycles'; over every
    finite pair the agreement for repeated measures.  Only the compared differences are
    held whole (Wilcoxon's test)."""
    kept, every = streamed.PairSums(), streamed.PairSums()
    difference, filled = np.empty(n), 0  # the compared differences, in order
    for part in row_blocks(n, rows):
        estimate, reference = store.read(name, part), store.read(reference_name, part)
        every.add(estimate, reference)
        if compared is not None:
            estimate = np.where(compared[part], estimate, np.nan)
            reference = np.where(compared[part], reference, np.nan)
            kept.add(estimate, reference)
        pair = np.isfinite(estimate) & np.isfinite(reference)
        found = (estimate - reference)[pair]
        difference[filled:filled + len(found)] = found
        filled += len(found)
    kept = kept if compared is not None else every
    difference = difference[:filled]
    if kept.n <= 50:  # small: as the whole-series statistics compute it
        row = stats.agreement(*_pairs_of(store, name, reference_name, compared))
        row = {c: row[c] for c in stats.STAT_COLUMNS}
    else:
        mean, sd, rms = kept.mean_sd_rms()
        row = {"Mean": mean, "S.D.": sd, "RMS": rms, "Correlation": kept.pearson(),
               "p-Value": streamed.wilcoxon_p(difference) if np.any(difference != 0)
               else np.nan}
    bias, sd = (float(difference.mean()), float(difference.std(ddof=1))) if len(difference) \
        else (np.nan, np.nan)
    del difference
    per_cycle = [] if cycles else None
    summaries = []
    for span, shifted in _unit_batches(units, UNIT_BATCH_ROWS):
        estimate, reference = store.read(name, span), store.read(reference_name, span)
        summaries.append(agr.unit_summaries(estimate, reference, shifted))
        if cycles:
            if compared is not None:
                estimate = np.where(compared[span], estimate, np.nan)
                reference = np.where(compared[span], reference, np.nan)
            frame = stats.cycle_agreement(estimate, reference, shifted)
            frame["start"] += span.start
            frame["stop"] += span.start
            per_cycle.append(frame)
    summary = agr.UnitSummary.join(summaries)
    table = None
    if cycles:
        table = pd.concat(per_cycle, ignore_index=True)
        table["cycle"] = np.arange(1, len(table) + 1)
    return _SeriesStatistics(row, bias, sd, table,
                             agr.agreement_from(summary, every.effective_correlation()),
                             summary.means)


def _pairs_of(store, name, reference_name, compared):
    estimate, reference = store.read(name), store.read(reference_name)
    if compared is not None:
        estimate = np.where(compared, estimate, np.nan)
        reference = np.where(compared, reference, np.nan)
    return estimate, reference


def _statistics(store: SeriesStore, test: str, angle_names: list, cycles: list, fs: float,
                n: int, rows_per_block: int) -> dict:
    """The tables of :class:`~armtrack.validation.validate.Validation`, one compared series
    at a time (:func:`_series_statistics`)."""
    rows = whole.TableRows(test)
    agreement_rows, difference_rows = [], []
    units = agr.analysis_units(n, cycles, fs)
    for joint in JOINTS:
        names, reference_names = _columns(joint), _columns(joint, "reference:")
        compared = np.ones(n, dtype=bool)
        for part in row_blocks(n, rows_per_block):
            compared[part] &= np.all(np.isfinite(store.read_columns(names, part)), axis=1)
            compared[part] &= np.all(np.isfinite(store.read_columns(reference_names, part)),
                                     axis=1)
        per_axis = []
        for axis, name, reference_name in zip(AXES, names, reference_names, strict=True):
            series = _series_statistics(store, name, reference_name, compared, cycles, units,
                                        n, rows_per_block)
            per_axis.append(series)
            rows.limits(joint, axis, series.bias,
                        *stats.limits_of_agreement(series.bias, series.sd), "m")
            agreement_rows.append({"test": test, "location": joint, "quantity": axis,
                                   **series.agreement})
            difference_rows += agr.difference_rows(test, joint, axis, series.unit_means)
        rows.position(joint, pd.DataFrame([series.row for series in per_axis])[stats.STAT_COLUMNS]
                      .mean())
        if cycles:
            rows.per_cycle(joint, _mean_over_axes([series.cycles for series in per_axis]))
    for key in angle_names:
        series = _series_statistics(store, key, f"reference:{key}", None, cycles, units, n,
                                    rows_per_block)
        rows.angle(key, series.row)
        rows.limits(key, "-", series.bias, *stats.limits_of_agreement(series.bias, series.sd),
                    "deg")
        if cycles:
            rows.per_cycle(key, series.cycles)
        agreement_rows.append({"test": test, "location": key, "quantity": "angle",
                               **series.agreement})
        difference_rows += agr.difference_rows(test, key, "angle", series.unit_means)
    ranged = ranges.range_tables(test, [_cycle_ranges(store, key, cycles)
                                        for key in angle_names])
    return {
        **rows.tables(),
        "agreement": pd.DataFrame(agreement_rows + ranged.agreement,
                                  columns=agr.AGREEMENT_COLUMNS),
        "cycle_differences": pd.DataFrame(difference_rows + ranged.differences,
                                          columns=agr.CYCLE_DIFFERENCE_COLUMNS),
        "ranges": ranged.ranges,
    }


def _cycle_ranges(store: SeriesStore, angle: str, cycles: list) -> ranges.CycleRanges:
    """:func:`armtrack.validation.ranges.cycle_ranges` of an angle, read in batches of
    cycles."""
    parts = [ranges.cycle_ranges(angle, store.read(angle, span),
                                 store.read(f"reference:{angle}", span), shifted, span.start)
             for span, shifted in _unit_batches(cycles, UNIT_BATCH_ROWS)]
    return (ranges.CycleRanges.join(parts) if parts
            else ranges.cycle_ranges(angle, np.zeros(0), np.zeros(0), []))


def _mean_over_axes(per_axis: list[pd.DataFrame]) -> pd.DataFrame:
    """The cycles' statistics of a joint from its axes' (as ``stats.cycle_agreement`` of
    the (N, 3) series gives them: NaN-ignoring means over the axes)."""
    out = per_axis[0].copy()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for column in stats.STAT_COLUMNS:
            out[column] = np.nanmean(np.column_stack([p[column] for p in per_axis]), axis=1)
    return out
