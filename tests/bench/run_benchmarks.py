"""armtrack benchmarks: accuracy on simulated tasks, orientation on BROAD, speed.

Run with ``make bench`` (or ``python tests/bench/run_benchmarks.py --out reports/benchmarks.md``).
Not collected by pytest.  Every figure in the written report is measured by this run.
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pandas as pd

from armtrack.core import memory
from armtrack.core.blas_threads import THREAD_VARIABLES
from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.core.geometry import rigid_transform
from armtrack.io import bids
from armtrack.reports.summary import recording_errors
from armtrack.simulate import random_geometry, simulate_task
from armtrack.tracking import lever_arms, orientation, relative_heading, zhou2008
from armtrack.tracking.pipeline import (
    calibrate_axes,
    calibrate_lambda,
    lambda_regression,
    track,
    upper_arm_axis_of,
)
from armtrack.validation.broad import broad_errors
from armtrack.validation.metrics import aligned_position_errors, rms

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data"
TASKS = ("reaching", "shrugging", "rotation", "circle", "rectangle")
SHOULDER_TASKS = ("reaching", "shrugging")
DURATION = {"circle": 40.0, "rectangle": 40.0}  # shorter than the 2-min demo, for run time
PAPER = {  # Zhou et al. 2008, RMS: wrist / elbow cm, flexion / rotation deg
    "reaching": {"wrist": 0.7, "elbow": 1.0, "flexion": 2.41},
    "shrugging": {"wrist": 0.7, "elbow": 0.5},
    "rotation": {"rotation": 4.83},
    "circle": {"wrist": 1.5},
    "rectangle": {"wrist": 1.2},
}


#: (label, tracking method, shoulder mode, λ orientation pipeline); "paper": the paper's
#: protocol, λ where the shoulder moves (shrugging), shoulder-originated elsewhere
VARIANTS = (
    ("armtrack", "armtrack", "estimate", None),
    ("armtrack, fixed shoulder", "armtrack", "fixed", None),
    ("vqf", "vqf", "fixed", None),
    ("zhou2008", "zhou2008", "paper", "zhou2008"),
    ("zhou2008, λ everywhere", "zhou2008", "lambda", "zhou2008"),
    ("λ on armtrack orientation", "armtrack", "lambda", "armtrack"),
)


def paper_mode(task: str) -> str:
    """The shoulder mode of the paper's protocol for a task."""
    return "lambda" if task in zhou2008.SHOULDER_ESTIMATOR_TASKS else "fixed"


def _quiet(function, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmtrackWarning)
        return function(*args, **kwargs)


def accuracy(seeds: int, rates, noises) -> pd.DataFrame:
    rows = []
    for fs in rates:
        for noise in noises:
            for seed in range(seeds):
                geometry = random_geometry(np.random.default_rng(1000 + seed))
                lengths = (geometry.upper_arm_length, geometry.forearm_length)
                cal = simulate_task("lambdacal", geometry, fs=fs, noise=noise, seed=500 + seed,
                                    optical=False)
                lambdas = {m: _quiet(calibrate_lambda, cal.imu, *lengths, method=m)
                           for m in ("zhou2008", "armtrack")}
                for task in TASKS:
                    session = simulate_task(task, geometry, fs=fs, noise=noise, seed=seed,
                                            optical=False, duration=DURATION.get(task))
                    truth = session.truth
                    refs = {j: truth[[f"{j}_{a}" for a in "xyz"]].to_numpy()
                            for j in ("wrist", "elbow", "shoulder")}
                    for label, method, mode, lam_method in VARIANTS:
                        if task not in SHOULDER_TASKS and label not in (
                                "armtrack", "vqf", "zhou2008", "zhou2008, λ everywhere"):
                            continue
                        result = _quiet(track, session.imu, *lengths, method,
                                        shoulder_mode=paper_mode(task) if mode == "paper"
                                        else mode,
                                        lambda_calibration=lambdas.get(lam_method))
                        est = {j: getattr(result, j) for j in refs}
                        transform = rigid_transform(np.vstack(list(est.values())),
                                                    np.vstack(list(refs.values())))
                        row = {"task": task, "fs": fs, "noise": noise, "seed": seed,
                               "method": label}
                        for joint in refs:
                            stats = aligned_position_errors(est[joint], refs[joint], transform)
                            row[joint] = 100 * stats["rms"]
                            row[f"{joint}_3d"] = 100 * stats["rms_3d"]
                        row["flexion"] = rms(np.rad2deg(result.elbow_flexion)
                                             - truth.elbow_flexion)
                        row["rotation"] = rms(np.rad2deg(result.forearm_rotation)
                                              - truth.forearm_rotation)
                        rows.append(row)
    return pd.DataFrame(rows)


def drift(seeds: int, minutes: float = 10.0) -> pd.DataFrame:
    """Shoulder and wrist error against time on long intermittent sessions (25 Hz)."""
    rows = []
    for seed in range(seeds):
        geometry = random_geometry(np.random.default_rng(2000 + seed))
        session = simulate_task("intermittent", geometry, fs=25.0, seed=seed, optical=False,
                                duration=60.0 * minutes)
        result = _quiet(track, session.imu, geometry.upper_arm_length,
                        geometry.forearm_length)
        t = session.truth.time.to_numpy()
        for joint in ("shoulder", "wrist"):
            ref = session.truth[[f"{joint}_{a}" for a in "xyz"]].to_numpy()
            err = np.linalg.norm(getattr(result, joint) - ref, axis=1)
            slope = np.polyfit(t / 60.0, err, 1)[0]
            per_minute = [float(np.sqrt(np.mean(err[(t >= 60 * m) & (t < 60 * (m + 1))] ** 2)))
                          for m in range(int(minutes))]
            rows.append({"seed": seed, "joint": joint, "slope_cm_per_min": 100 * slope,
                         "max_cm": 100 * err.max(),
                         **{f"min{m + 1}": 100 * v for m, v in enumerate(per_minute)}})
    return pd.DataFrame(rows)


def broad() -> pd.DataFrame | None:
    import scipy.io
    import vqf

    folder = SHARED / "broad"
    if not folder.exists():
        return None
    rows = []
    for path in sorted(folder.glob("*.mat")):
        data = scipy.io.loadmat(path, squeeze_me=True)
        fs = float(data["sampling_rate"])
        gyr, acc, mag = (np.ascontiguousarray(data[k]) for k in ("imu_gyr", "imu_acc", "imu_mag"))
        ref, movement = data["opt_quat"], data["movement"].astype(bool)
        estimates = {
            "offlineVQF 9D (package, raw rates)": vqf.offlineVQF(gyr, acc, mag, 1 / fs)["quat9D"],
            "offlineVQF 6D (package, raw rates)": vqf.offlineVQF(gyr, acc, None, 1 / fs)["quat6D"],
            "armtrack vqf (9D, mid-step rates)":
                orientation.estimate_orientation(gyr, acc, mag, fs, "vqf"),
            "armtrack vqf6d (mid-step rates)":
                orientation.estimate_orientation(gyr, acc, mag, fs, "vqf6d"),
            "armtrack vqf, --rate-timing interval (BROAD's sensor)":
                orientation.estimate_orientation(gyr, acc, mag, fs, "vqf",
                                                 rate_timing="interval"),
            "armtrack strapdown (paper, eq. 2)":
                orientation.estimate_orientation(gyr, acc, mag, fs, "strapdown"),
        }
        for name, quat in estimates.items():
            errors = broad_errors(quat, ref, movement)
            rows.append({"trial": path.stem, "estimator": name, **errors})
    return pd.DataFrame(rows)


def _long_recording(folder: Path, minutes: int, fs: float) -> Path:
    """A 1-hour two-sensor recording: simulated 1-minute sessions laid end to end.

    Each session starts and ends in the still start pose, so the joins are continuous.
    """
    session = simulate_task("reaching", fs=fs, seed=1, optical=False, duration=60.0)
    rec = session.imu
    for point in rec.points.values():
        for kind in ("acc", "gyr", "mag"):
            setattr(point, kind, np.tile(getattr(point, kind), (minutes, 1)))
    path = bids.motion_path(folder, "01", "long", "imu")
    bids.write_motion(path, rec)
    bids.write_participants(folder, pd.DataFrame({"upper_arm_length": [0.3],
                                                  "forearm_length": [0.26]}, index=["01"]))
    return path


def _repeated_recording(source: Path, folder: Path, times: int) -> Path:
    """``source`` (a recording that starts and ends in its still start pose) laid end to
    end ``times`` times, its rows copied as bytes (a day-long file in seconds)."""
    import json

    path = bids.motion_path(folder, "01", "long", "imu")
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = source.read_bytes()
    with open(path, "wb") as handle:
        for _ in range(times):
            handle.write(rows)
    channels, sidecar = bids.sidecar_paths(source)
    target_channels, target_sidecar = bids.sidecar_paths(path)
    target_channels.write_bytes(channels.read_bytes())
    meta = json.loads(sidecar.read_text())
    meta["RecordingDuration"] = meta["RecordingDuration"] * times
    target_sidecar.write_text(json.dumps(meta, indent=2) + "\n")
    bids.write_participants(folder, pd.DataFrame({"upper_arm_length": [0.3],
                                                  "forearm_length": [0.26]}, index=["01"]))
    return path


#: runs a command and reports its wall time (s), the peak resident memory of the largest
#: process it started, and (where /proc lists children) the peak of the resident memory of
#: the command and its child processes together, sampled every 0.2 s (the command's VQF
#: worker runs beside it)
MEASURED = """
import os, resource, subprocess, sys, threading, time

def tree_rss(pid):
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        try:
            with open(f"/proc/{p}/status") as f:
                total += next(int(l.split()[1]) for l in f if l.startswith("VmRSS:")) * 1024
            with open(f"/proc/{p}/task/{p}/children") as f:
                todo += [int(c) for c in f.read().split()]
        except (OSError, StopIteration, ValueError):
            pass
    return total

t = time.perf_counter()
proc = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL)
together = [0]
def sample():
    while proc.poll() is None:
        together[0] = max(together[0], tree_rss(proc.pid))
        time.sleep(0.2)
watcher = threading.Thread(target=sample, daemon=True)
if os.path.exists(f"/proc/{os.getpid()}/task/{os.getpid()}/children"):
    watcher.start()
if proc.wait():
    sys.exit(proc.returncode)
wall = time.perf_counter() - t
peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
print(wall, peak * (1 if sys.platform == "darwin" else 1024), together[0] or "nan")
"""


def _measured(command: list, together: bool = False) -> tuple:
    """Wall time (s) and peak resident memory (bytes) of a command; with ``together``
    also the peak of the command and its child processes summed (NaN where not known)."""
    out = subprocess.run([sys.executable, "-c", MEASURED, *map(str, command)], check=True,
                         capture_output=True, text=True).stdout.split()
    measured = (float(out[0]), float(out[1]))
    return (*measured, float(out[2])) if together else measured


def long_tracking(hours: int = 24, repeats: int = 3) -> dict:
    """``armtrack track`` on one hour and on ``hours`` hours at 100 Hz (two sensors): time
    and peak memory; and windowed against whole tracking on two hours."""
    exe = Path(sys.executable).with_name("armtrack")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        one = _long_recording(tmp / "one", 60, 100.0)
        hour, hour_windows = [], []
        for i in range(repeats):  # interleaved: the machine's speed drifts
            hour.append(_measured([exe, "track", one, "--out", tmp / f"one{i}.tsv",
                                   "--quiet"], together=True))
            hour_windows.append(_measured([exe, "track", one, "--out",
                                           tmp / f"windows{i}.tsv", "--window", "300",
                                           "--quiet"]))
        hour_s = float(np.median([h[0] for h in hour]))
        hour_peak = max(h[1] for h in hour)
        windows_hour_s = float(np.median([h[0] for h in hour_windows]))
        windows_hour_peak = max(h[1] for h in hour_windows)
        two = _repeated_recording(one, tmp / "two", 2)
        _measured([exe, "track", two, "--out", tmp / "two_whole.tsv", "--window", "0",
                   "--quiet"])
        windows_s, windows_peak = _measured([exe, "track", two, "--out",
                                             tmp / "two_windows.tsv", "--quiet"])
        whole = pd.read_csv(tmp / "two_whole.tsv", sep="\t")
        windowed = pd.read_csv(tmp / "two_windows.tsv", sep="\t")
        positions = [c for c in whole.columns if c.endswith(("_x", "_y", "_z"))]
        angles = [c for c in whole.columns if c not in positions and c not in
                  ("time", "interpolated")]
        for name in ("one0.tsv", "two_whole.tsv", "two_windows.tsv"):
            (tmp / name).unlink()
        for path in list((tmp / "two").rglob("*_motion.tsv")):
            path.unlink()
        day = _repeated_recording(one, tmp / "day", hours)
        # twice, the median (here: the mean) of the two: a single run of this virtual
        # machine varies by 15 % (70-80 s for the same code)
        days = []
        for i in range(2):
            if i:  # the table and its sidecar of the run before
                (tmp / "day.tsv").unlink()
                (tmp / "day.json").unlink()
            days.append(_measured([exe, "track", day, "--out", tmp / "day.tsv", "--quiet"],
                                  together=True))
        day_s = float(np.median([d[0] for d in days]))
        day_peak, day_together = max(d[1] for d in days), max(d[2] for d in days)
        # the 1-hour time again right after the day run: this machine's speed drifts over
        # minutes, and the ratio compares the two
        for i in range(repeats):
            hour.append(_measured([exe, "track", one, "--out", tmp / f"after{i}.tsv",
                                   "--quiet"], together=True))
        hour_s = float(np.median([h[0] for h in hour]))
        day_rows = sum(1 for _ in open(tmp / "day.tsv", "rb")) - 1
    return {"hours": hours, "hour_s": hour_s, "hour_peak_mb": hour_peak / 1e6,
            "hour_together_mb": max(h[2] for h in hour) / 1e6,
            "day_together_mb": day_together / 1e6,
            "hour_windows_s": windows_hour_s, "hour_windows_peak_mb": windows_hour_peak / 1e6,
            "day_s": day_s, "day_runs_s": [d[0] for d in days],
            "day_peak_mb": day_peak / 1e6, "day_rows": day_rows,
            "day_ratio": day_s / (hours * hour_s),
            "two_hour_windows_s": windows_s, "two_hour_windows_peak_mb": windows_peak / 1e6,
            "two_hour_position_diff_mm": 1000 * float(
                (windowed[positions] - whole[positions]).abs().max().max()),
            "two_hour_angle_diff_deg": float(
                (windowed[angles] - whole[angles]).abs().max().max())}


#: minutes of the reaching session the validation benchmarks lay end to end
VALIDATION_MINUTES = 10.0


@functools.lru_cache(maxsize=1)
def _validation_session() -> tuple:
    """The :data:`VALIDATION_MINUTES` reaching session (100 Hz IMUs, 200 Hz markers) that
    :func:`long_validation` and :func:`c3d_validation` lay end to end, simulated and
    tracked once: ``(tracked, rows, optical, frames)``, the track result, its rows of those
    minutes, the markers (MarkerTable) and their frames of those minutes."""
    from armtrack.io.markers import from_recording

    minutes = VALIDATION_MINUTES
    session = _quiet(simulate_task, "reaching", fs=100.0, seed=1, duration=60 * minutes)
    tracked = _quiet(track, session.imu, 0.3, 0.26)
    optical = from_recording(session.optical)
    return (tracked, tracked.to_array()[:int(60 * minutes * 100)], optical,
            int(60 * minutes * optical.sampling_frequency))


def _tiled_track_file(path: Path, rows: np.ndarray, times: int, tracked) -> Path:
    """A track table (and its sidecar) of ``rows`` laid end to end ``times`` times, its time
    column running on at 100 Hz."""
    from armtrack.io.track_table import write_track_sidecar
    from armtrack.io.tsv import write_array
    from armtrack.tracking.pipeline import TRACK_COLUMNS

    table = np.tile(rows, (times, 1))
    table[:, 0] = rows[0, 0] + np.arange(len(table)) / 100.0
    write_array(path, table, TRACK_COLUMNS)
    write_track_sidecar(path, tracked.info.sidecar())
    return path


def long_validation(sessions: int = 6, extra_markers: int = 40, day_sessions: int = 144
                    ) -> dict:
    """``armtrack validate`` on an hour of optical markers at 200 Hz: a 10-minute reaching
    session (100 Hz IMUs, its track table and its markers cut to the same 10 minutes) laid
    end to end ``sessions`` times; once with the simulator's marker set, once with
    ``extra_markers`` more (a lab's whole-body set, which validation does not read), and
    once twice as long (how memory grows with the length); in windows on 1, 2 and 4 times
    that and on ``day_sessions`` sessions (24 h by default; 0: not), whose files are
    written a block at a time.  Wall time and peak memory of the whole command, and
    whether the first two give the same tables."""
    import json

    exe = Path(sys.executable).with_name("armtrack")
    tracked, rows, optical, frames = _validation_session()
    minutes = VALIDATION_MINUTES
    result = {"sessions": sessions, "minutes": sessions * minutes,
              "rate": optical.sampling_frequency, "markers": len(optical.positions),
              "extra_markers": extra_markers}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        outputs = {}
        runs = (("set", sessions, 0, []), ("whole_body", sessions, extra_markers, []),
                ("twice", 2 * sessions, 0, []),
                ("windows", sessions, 0, ["--window", "300"]),
                ("twice_windows", 2 * sessions, 0, ["--window", "300"]),
                ("four_windows", 4 * sessions, 0, ["--window", "300"]))
        for label, times, extra, options in runs:
            track_file = _tiled_track_file(tmp / f"track-{label}.tsv", rows, times, tracked)
            markers = {k: np.tile(v[:frames], (times, 1)) for k, v in optical.positions.items()}
            anchor = markers["acromion"]
            markers.update({f"body_{k:02d}": anchor + 0.01 * (k + 1) for k in range(extra)})
            recording = bids.Recording(optical.sampling_frequency, {
                name: bids.TrackedPoint(name, pos=p) for name, p in markers.items()})
            path = bids.motion_path(tmp / label, "01", "reaching", "optical")
            bids.write_motion(path, recording)
            del recording, markers, anchor
            wall, peak = _measured([exe, "validate", track_file, path, "--out", tmp / f"v-{label}",
                                    "--no-figures", *options])
            result[f"{label}_s"], result[f"{label}_peak_mb"] = wall, peak / 1e6
            result[f"{label}_file_mb"] = path.stat().st_size / 1e6
            outputs[label] = {f.name: f.read_bytes() for f in (tmp / f"v-{label}").glob("*.tsv")}
            path.unlink()
            track_file.unlink()
        if day_sessions:
            _day_validation(tmp, rows, tracked, optical, frames, day_sessions, result, exe)
        sync = json.loads((tmp / "v-set" / "sync.json").read_text())
        result["lag_s"], result["correlation"] = sync["lag_s"], sync["correlation"]
    result["identical"] = outputs["set"] == outputs["whole_body"]
    result["windows_difference"] = max(_table_difference(outputs[whole], outputs[windowed])
                                       for whole, windowed in (("set", "windows"),
                                                               ("twice", "twice_windows")))
    return result


def c3d_validation(sessions: int = 6) -> dict:
    """``armtrack validate`` of the same hour of markers as :func:`long_validation`, as a
    C3D file (Intel floats, mm): whole (``--window 0``) and in windows (``--window 300``),
    wall time, peak memory and whether their tables agree; beside them the peak memory of
    a process that only reads the file with ezc3d (the reader validation used before it
    read a C3D a block at a time)."""
    from armtrack.io.markers import MarkerTable, write_c3d

    exe = Path(sys.executable).with_name("armtrack")
    tracked, rows, optical, frames = _validation_session()
    result = {"minutes": sessions * VALIDATION_MINUTES, "rate": optical.sampling_frequency,
              "markers": len(optical.positions)}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        track_file = _tiled_track_file(tmp / "sub-01_task-reaching_track.tsv", rows,
                                       sessions, tracked)
        path = write_c3d(tmp / "reaching.c3d", MarkerTable(optical.sampling_frequency, {
            k: np.tile(v[:frames], (sessions, 1)) for k, v in optical.positions.items()}))
        result["file_mb"] = path.stat().st_size / 1e6
        outputs = {}
        for label, window in (("whole", "0"), ("windows", "300")):
            wall, peak = _measured([exe, "validate", track_file, path, "--out", tmp / label,
                                    "--no-figures", "--quiet", "--window", window])
            result[f"{label}_s"], result[f"{label}_peak_mb"] = wall, peak / 1e6
            outputs[label] = {f.name: f.read_bytes() for f in (tmp / label).glob("*.tsv")}
        _, peak = _measured([sys.executable, "-c", f"import ezc3d; ezc3d.c3d({str(path)!r})"])
        result["ezc3d_peak_mb"] = peak / 1e6
    result["windows_difference"] = _table_difference(outputs["whole"], outputs["windows"])
    return result


def _day_validation(tmp: Path, rows: np.ndarray, tracked, optical, frames: int,
                    sessions: int, result: dict, exe: Path) -> None:
    """``armtrack validate`` (the default: windows) of ``sessions`` sessions laid end to
    end, the track table and the markers written a session at a time."""
    from armtrack.io.track_table import write_track_sidecar
    from armtrack.io.tsv import ArrayWriter
    from armtrack.tracking.pipeline import TRACK_COLUMNS

    track_file = tmp / "track-day.tsv"
    with ArrayWriter(track_file, TRACK_COLUMNS) as writer:
        for k in range(sessions):
            block = rows.copy()
            block[:, 0] = rows[0, 0] + (k * len(rows) + np.arange(len(rows))) / 100.0
            writer.write(block)
    write_track_sidecar(track_file, tracked.info.sidecar())
    one = bids.Recording(optical.sampling_frequency, {
        name: bids.TrackedPoint(name, pos=p[:frames]) for name, p in optical.positions.items()})
    peaks = np.concatenate([np.nanmax(np.abs(p[:frames]), axis=0)
                            for p in optical.positions.values()])
    path = bids.motion_path(tmp / "day", "01", "reaching", "optical")
    bids.write_motion_blocks(path, (one for _ in range(sessions)), bids.motion_decimals(peaks))
    wall, peak = _measured([exe, "validate", track_file, path, "--out", tmp / "v-day",
                            "--no-figures", "--quiet"])
    result.update({"day_sessions": sessions, "day_s": wall, "day_peak_mb": peak / 1e6,
                   "day_file_mb": path.stat().st_size / 1e6})
    path.unlink()
    track_file.unlink()


def _table_difference(first: dict, second: dict) -> float:
    """The largest difference between the numbers of two sets of TSV files (name to
    bytes); inf where their names, columns or rows differ."""
    import io

    if set(first) != set(second):
        return float("inf")
    worst = 0.0
    for name in first:
        a, b = (pd.read_csv(io.BytesIO(x[name]), sep="\t") for x in (first, second))
        if list(a.columns) != list(b.columns) or len(a) != len(b):
            return float("inf")
        numbers = a.select_dtypes("number").columns
        if len(numbers):
            worst = max(worst, float(np.nanmax(np.abs(a[numbers].to_numpy(float)
                                                      - b[numbers].to_numpy(float)))))
    return worst


def _mtmanager_export(path: Path, session, point: str, hours: float) -> None:
    """An MT Manager ASCII export (``//`` header, PacketCounter, SampleTimeFine, Acc, Gyr,
    Mag, Quat) of one simulated sensor, its minute laid end to end for ``hours``."""
    from armtrack.io.tsv import format_table

    sensor = session.imu.points[point]
    times = int(round(hours * 60))
    quat = np.tile(session.truth[[f"{point}_q{c}" for c in "wxyz"]].to_numpy(), (times, 1))
    body = np.column_stack([np.tile(x, (times, 1)) for x in (sensor.acc, sensor.gyr,
                                                              sensor.mag / 50.0)] + [quat])
    rows = len(body)
    counters = np.column_stack([np.arange(rows) % 65536, 100 * np.arange(rows)])
    names = (["PacketCounter", "SampleTimeFine"] + [f"{k}_{a}" for k in ("Acc", "Gyr", "Mag")
                                                     for a in "XYZ"]
             + [f"Quat_q{k}" for k in range(4)])
    with open(path, "wb") as handle:
        handle.write(b"// Start Time: Unknown\n// Update Rate: 100.0Hz\n"
                     + "\t".join(names).encode() + b"\n")
        for start in range(0, rows, 1_000_000):
            part = slice(start, start + 1_000_000)
            handle.write(format_table(np.column_stack([counters[part], body[part]]),
                                      [0, 0] + [6] * 9 + [9] * 4))


def long_import(hours=(1, 4)) -> list[dict]:
    """``armtrack import mtmanager`` of two 100 Hz exports ``hours`` long (a 1-minute
    reaching session laid end to end): wall time and peak resident memory."""
    exe = Path(sys.executable).with_name("armtrack")
    session = _quiet(simulate_task, "reaching", fs=100.0, seed=1, optical=False,
                     duration=60.0)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for length in hours:
            files = [tmp / f"{point}-{length}h.txt" for point in ("upper_arm", "forearm")]
            for path, point in zip(files, ("upper_arm", "forearm"), strict=True):
                _mtmanager_export(path, session, point, length)
            wall, peak = _measured([exe, "import", "mtmanager", *files, "--out",
                                    tmp / f"out{length}", "--subject", "01", "--task", "day"])
            rows.append({"hours": length, "file_mb": sum(p.stat().st_size for p in files) / 1e6,
                         "time_s": wall, "peak_mb": peak / 1e6})
            for path in files:
                path.unlink()
            shutil.rmtree(tmp / f"out{length}")
    return rows


def xbus_import(minutes=(10, 30), fs: float = 100.0) -> list[dict]:
    """``armtrack import xbus`` of two raw logs ``minutes`` long at ``fs`` Hz (virtual MTi
    in the captured MTi-G-710's layout, a reaching session's signals): wall time and peak
    resident memory of the whole command."""
    from armtrack.acquire.virtual import VirtualMTi

    exe = Path(sys.executable).with_name("armtrack")
    longest = max(minutes)
    session = _quiet(simulate_task, "reaching", fs=fs, seed=2, optical=False,
                     duration=longest * 60 + 1)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for length in minutes:
            logs = []
            for k, point in enumerate(("upper_arm", "forearm")):
                p = session.imu.points[point]
                device = VirtualMTi(p.acc, p.gyr, p.mag, fs, seed=k, layout="mti-g-710")
                device._close()
                path = tmp / f"{point}-{length}.bin"
                path.write_bytes(device.stream_bytes(int(length * 60 * fs)))
                logs.append(path)
            wall, peak = _measured([exe, "import", "xbus", *logs, "--out", tmp / f"out{length}",
                                    "--subject", "01", "--task", "day"])
            rows.append({"minutes": length, "file_mb": sum(q.stat().st_size for q in logs) / 1e6,
                         "frames": 2 * int(length * 60 * fs), "time_s": wall,
                         "peak_mb": peak / 1e6})
            for path in logs:
                path.unlink()
            shutil.rmtree(tmp / f"out{length}")
    return rows


BASELINE = """
import sys, numpy as np, vqf
from armtrack.io import bids
{imported}rec = bids.read_motion(sys.argv[1])
for p in rec.points.values():
    vqf.offlineVQF(np.ascontiguousarray(p.gyr), np.ascontiguousarray(p.acc),
                   np.ascontiguousarray(p.mag), 1.0 / rec.sampling_frequency)
"""


def speed(repeats: int = 5) -> dict:
    exe = Path(sys.executable).with_name("armtrack")
    with tempfile.TemporaryDirectory() as tmp:
        path = _long_recording(Path(tmp), 60, 100.0)
        baseline, small, tracked, fixed, cut = [], [], [], [], []
        # the command chooses ordinary pages for its arrays and has freed ones reused
        # (armtrack.core.memory), and BLAS in the calling thread (armtrack.core.blas_threads);
        # the baseline as a plain process, and given the same choices
        pages = {**os.environ, "NUMPY_MADVISE_HUGEPAGE": "0",
                 "MALLOC_MMAP_THRESHOLD_": str(memory.HEAP_BLOCK_LIMIT),
                 "MALLOC_TRIM_THRESHOLD_": str(memory.KEPT_FREE_MEMORY),
                 **{name: os.environ.get(name, "1") for name in THREAD_VARIABLES}}
        # and its imports kept out of the garbage collector's passes (armtrack.core.garbage)
        frozen = ("import gc; gc.disable()\n"
                  + BASELINE.format(imported="gc.freeze(); gc.enable()\n"))
        for i in range(repeats):
            for times, env, program in ((baseline, None, BASELINE.format(imported="")),
                                        (small, pages, frozen)):
                t = time.perf_counter()
                subprocess.run([sys.executable, "-c", program, str(path)], check=True,
                               env=env)
                times.append(time.perf_counter() - t)
            for times, extra in ((tracked, []), (fixed, ["--shoulder", "fixed"]),
                                 (cut, ["--repetitions", "on"])):
                out = Path(tmp) / f"track{i}{len(extra)}{extra[-1] if extra else ''}.tsv"
                t = time.perf_counter()
                subprocess.run([str(exe), "track", str(path), "--out", str(out), "--quiet",
                                *extra], check=True)
                times.append(time.perf_counter() - t)
        samples = bids.read_motion(path).n_samples
    b, p, k, f, c = (float(np.median(x)) for x in (baseline, small, tracked, fixed, cut))
    # runs are interleaved (baselines, track, fixed); each run's own ratio shows the spread
    ratios = np.asarray(tracked) / np.asarray(baseline)
    return {"samples": samples, "baseline_s": b, "track_s": k, "ratio": k / b,
            "repeats": repeats, "ratio_range": (float(ratios.min()), float(ratios.max())),
            "fixed_s": f, "fixed_ratio": f / b, "samples_per_s": 2 * samples / k,
            "repetitions_s": c, "repetitions_ratio": c / b,
            "small_pages_baseline_s": p, "small_pages_ratio": k / p}


def _without_creation_time(path: Path) -> bytes:
    if path.name.endswith("_lambda.json"):
        import json

        data = json.loads(path.read_text())
        data.pop("created", None)
        return json.dumps(data, sort_keys=True).encode()
    return path.read_bytes()


def _timed_batches(exe: Path, tmp: Path, command: list[str], workers: int,
                   subjects: list[str], repeats: int = 1) -> dict:
    """Serial, cluster and halves-at-once runs of a batch, interleaved ``repeats`` times
    (this virtual machine's speed drifts by a quarter within minutes): median wall times,
    each serial and cluster pair's ratio, and whether the first pair's outputs match."""
    walls = {"serial": [], "cluster": []}
    trees = []
    halves = []
    for run in range(repeats):
        for label, extra in (("serial", []), ("cluster", ["--jobs", str(workers)])):
            out = tmp / f"{command[0]}-{label}-{run}"
            t = time.perf_counter()
            subprocess.run([str(exe), *command, "--out", str(out), "--quiet", *extra],
                           check=True, stdout=subprocess.DEVNULL)
            walls[label].append(time.perf_counter() - t)
            if run == 0:
                # what the batch computes (an executed notebook's own files carry run
                # times, and a λ file its creation time)
                trees.append({p.relative_to(out): _without_creation_time(p)
                              for p in sorted(out.rglob("*"))
                              if p.suffix in (".tsv", ".json", ".md")})
            shutil.rmtree(out)
        halves.append(_halves_at_once(exe, tmp, command, subjects, workers, run))
    ratios = np.asarray(walls["cluster"]) / np.asarray(walls["serial"])
    return {"serial_s": float(np.median(walls["serial"])),
            "cluster_s": float(np.median(walls["cluster"])),
            "ratio": float(np.median(ratios)),
            "ratio_range": (float(ratios.min()), float(ratios.max())), "repeats": repeats,
            "ratios": [float(r) for r in ratios],
            "files": len(trees[0]), "identical": trees[0] == trees[1],
            "halves_s": float(np.median(halves))}


def _halves_at_once(exe: Path, tmp: Path, command: list[str], subjects: list[str],
                    parts: int, run: int = 0) -> float:
    """Wall time of the batch split into ``parts`` serial commands (``--subject``), one per
    core, run at once: what a perfect scheduler could reach on this machine, whatever the
    cluster costs (the cores share their caches and memory bandwidth)."""
    groups = [subjects[k::parts] for k in range(parts)]
    # report takes the subjects instead of --all; track takes them with it
    command = [a for a in command if a != "--all"] if command[0] == "report" else command
    t = time.perf_counter()
    running = [subprocess.Popen([str(exe), *command,
                                 "--out", str(tmp / f"{command[0]}-part{k}-{run}"),
                                 "--quiet", *[a for s in group for a in ("--subject", s)]],
                                stdout=subprocess.DEVNULL)
               for k, group in enumerate(groups)]
    for process in running:
        if process.wait():
            raise RuntimeError(f"{command[0]} on a part of the study failed")
    return time.perf_counter() - t


def dask_batch(subjects: int = 20, workers: int = 2) -> dict:
    """A simulated study of ``subjects`` subjects (all tasks, 25 Hz) through ``armtrack
    report --all`` and, at 100 Hz, ``armtrack track --all``: serial, then on a LocalCluster
    of ``workers`` processes; wall times of the whole commands and whether the outputs
    match."""
    from armtrack.simulate import make_demo

    exe = Path(sys.executable).with_name("armtrack")
    result = {"subjects": subjects, "workers": workers}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        study = make_demo(tmp / "study", n_subjects=subjects)
        labels = list(bids.read_participants(study).index)
        result["report"] = _timed_batches(exe, tmp, ["report", "--all", "--data", str(study)],
                                          workers, labels)
        fast = make_demo(tmp / "study100", n_subjects=subjects, fs=100.0,
                         tasks=("reaching", "shrugging", "rotation", "circle", "rectangle"))
        # tasks of a second: single pairs' ratios spread by 0.3 on this machine, so 5 pairs
        result["track"] = _timed_batches(exe, tmp, ["track", "--all", "--data", str(fast)],
                                         workers, labels, repeats=5)
    return result


def dask_section(batch: dict) -> list[str]:
    """The lines of ``## A study on Dask`` for a :func:`dask_batch` result."""
    lines = ["## A study on Dask", "",
             f"A simulated study of {batch['subjects']} subjects, one task per subject, "
             "whole commands, serial and on a local Dask cluster of "
             f"{batch['workers']} workers (`--jobs {batch['workers']}`: one in the "
             f"command's own process, {batch['workers'] - 1} in "
             f"{'a worker process' if batch['workers'] == 2 else 'worker processes'}); "
             "target "
             "<= 0.6 x serial, outputs byte-identical (the TSV, JSON and Markdown files "
             "a batch computes; a λ file's creation time left out).", "",
             "| batch | files | serial (s) | local cluster (s) | ratio | target | "
             "identical | halves at once (s) | their ratio |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, label in (("report", "`report --all` (all tasks, 25 Hz: the notebooks)"),
                        ("track", "`track --all` (5 tasks, 100 Hz)")):
        r = batch[name]
        ratio = r["ratio"]
        spread = (f" ({_fmt(r['ratio_range'][0])}-{_fmt(r['ratio_range'][1])})"
                  if r["repeats"] > 1 else "")
        label += f", {r['repeats']} runs" if r["repeats"] > 1 else ""
        lines.append(f"| {label} | {r['files']} | {_fmt(r['serial_s'], 1)} | "
                     f"{_fmt(r['cluster_s'], 1)} | {_fmt(ratio)}{spread} | "
                     f"{'met' if ratio <= 0.6 else '**missed**'} | "
                     f"{'yes' if r['identical'] else '**no**'} | "
                     f"{_fmt(r['halves_s'], 1)} | {_fmt(r['halves_s'] / r['serial_s'])} |")
    lines += ["", f"`halves at once`: the study split into {batch['workers']} serial "
              "commands of alternate subjects (`--subject`), started together, no "
              "cluster: the same split without Dask, to tell the cluster's own costs "
              "from the machine's (two busy processes on its two cores each run slower "
              "than one alone, by an amount that varies from run to run on this virtual "
              "machine). With several runs: serial and cluster runs interleaved, the "
              "median of each and of the runs' ratios (their range in brackets), and "
              "the median of as many halves at once, each run after its pair.", "",
              "What the cluster costs beyond the tasks: the command imports Dask (about "
              "0.7 s on this machine) before the worker in its process takes tasks; each "
              "worker process, started as the command starts "
              "(`armtrack.reports.worker_process`), imports Dask, numpy, scipy, pandas "
              "and vqf meanwhile (about 1.5 s) and joins the scheduler when it is up."]
    return lines


def recorder_load(minutes: float = 10.0, speed: float = 5.0, fs: float = 100.0) -> dict:
    """Record two virtual MTi (1 % corrupted bytes) for ``minutes`` of device time.

    The virtual devices run in a forked child process, ``speed`` times faster than real
    time; this process only records, so its CPU time (``getrusage``) over the wall time is
    the recorder's load at that speed, and divided by ``speed`` its real-time load.
    """
    import multiprocessing
    import resource

    import serial

    from armtrack.acquire.devices import DeviceThread, XbusDevice, XbusStream
    from armtrack.acquire.recorder import Recorder, record
    from armtrack.acquire.virtual import Faults, VirtualMTi, compare_sent

    session = simulate_task("intermittent", fs=fs, seed=3, optical=False,
                            duration=minutes * 60 + 30)
    points = ("upper_arm", "forearm")
    devices = [VirtualMTi(session.imu.points[p].acc, session.imu.points[p].gyr,
                          session.imu.points[p].mag, fs, speed=speed, seed=i,
                          faults=Faults(corrupt=0.01)) for i, p in enumerate(points)]
    context = multiprocessing.get_context("fork")
    parent_end, child_end = context.Pipe()

    def serve():
        for device in devices:
            device.start()
        child_end.recv()
        for device in devices:
            device.stop()
        child_end.send([device.sent for device in devices])

    child = context.Process(target=serve, daemon=True)
    child.start()
    with tempfile.TemporaryDirectory() as tmp:
        recorder = Recorder(Path(tmp), "01", "load", fs, list(points), mag_unit="uT")
        handles = recorder.open()
        threads, ports = [], []
        for device, point in zip(devices, points, strict=True):
            port = serial.serial_for_url(device.port, timeout=0.05)
            mti = XbusDevice(port)
            mti.go_to_config()
            mti.set_output_configuration(int(fs))
            mti.go_to_measurement()
            ports.append(port)
            threads.append(DeviceThread(point, port, XbusStream(rate=fs), handles[point]))
        usage = resource.getrusage(resource.RUSAGE_SELF)
        cpu0 = usage.ru_utime + usage.ru_stime
        wall = time.perf_counter()
        status = record(recorder, threads, duration=minutes * 60, progress=False)
        wall = time.perf_counter() - wall
        usage = resource.getrusage(resource.RUSAGE_SELF)
        cpu = usage.ru_utime + usage.ru_stime - cpu0
        parent_end.send("stop")
        for device, sent in zip(devices, parent_end.recv(), strict=True):
            device.sent = sent
        child.join(timeout=10)
        for port in ports:
            port.close()
        recording = bids.read_motion(recorder.motion)
        kept = [compare_sent(d, recording.points[p].acc)
                for d, p in zip(devices, points, strict=True)]
        stats = {p: vars(st) for p, st in recorder.stats.items()}
    return {"minutes": minutes, "speed": speed, "rows": recording.n_samples, "wall_s": wall,
            "cpu_s": cpu, "status": status, "stats": stats,
            "missing_good": [len(k.missing_good) for k in kept],
            "foreign": [k.foreign for k in kept],
            "one_clock": [len(k.shifts) == 1 for k in kept],
            "received": [len(k.found) for k in kept]}


def _scored(result, truth) -> dict:
    """The accuracy table's metrics (:func:`armtrack.reports.summary.recording_errors`):
    per-axis RMS after one rigid alignment (cm), angles (deg)."""
    errors = recording_errors(result, truth)
    return {"wrist": errors["wrist_rms_cm"], "elbow": errors["elbow_rms_cm"],
            "shoulder": errors["shoulder_rms_cm"], "flexion": errors["elbow_flexion_rms_deg"],
            "rotation": errors["forearm_rotation_rms_deg"]}


def human_motion(seeds: int) -> pd.DataFrame | None:
    """IMUs synthesised from the real wheelchair-racing markers (../shared/data/human-motion,
    right arm, y up): armtrack (with and without the hinge correction), plain VQF and zhou2008
    with the shoulder fixed, 25 and 100 Hz, each seed a different sensor roll and noise.
    Then a left arm: the markers mirrored in a vertical plane, the left arm's segments built
    from them (:mod:`armtrack.simulate.from_markers`), tracked as a left arm (9D methods)."""
    from armtrack.io.markers import mirror_markers, read_markers
    from armtrack.simulate.from_markers import landmark_labels, simulate_from_markers

    path = SHARED / "human-motion" / "kinematics_racing_full.c3d"
    if not path.exists():
        return None
    table = read_markers(path)
    rows = []
    for fs in (25.0, 100.0):
        for seed in range(seeds):
            session = simulate_from_markers(mirror_markers(table, 0), side="left", up="y",
                                            labels=landmark_labels("right"), fs=fs, seed=seed)
            lengths = session.info["measured_lengths_m"]
            for label, method, options in (
                    ("armtrack", "armtrack", {}), ("vqf", "vqf", {}),
                    ("zhou2008", "zhou2008", {"shoulder_mode": "fixed"})):
                result = _quiet(track, session.imu, lengths["upper_arm_length"],
                                lengths["forearm_length"], method, **options)
                rows.append({"arm": "left", "fs": fs, "seed": seed, "method": label,
                             **_scored(result, session.truth)})
            session = simulate_from_markers(table, up="y", fs=fs, seed=seed)
            lengths = session.info["measured_lengths_m"]
            without_mag = _without_magnetometers(session.imu)
            for label, method, options, recording in (
                    ("armtrack", "armtrack", {}, session.imu),
                    ("armtrack, hinge correction", "armtrack", {"hinge_correction": True},
                     session.imu),
                    ("vqf", "vqf", {}, session.imu),
                    ("zhou2008", "zhou2008", {"shoulder_mode": "fixed"}, session.imu),
                    ("armtrack 6D (relative heading)", "armtrack", {}, without_mag),
                    ("armtrack 6D, hinge correction only", "armtrack",
                     {"relative_heading": False}, without_mag),
                    ("armtrack 6D, no heading correction", "armtrack",
                     {"relative_heading": False, "hinge_correction": False}, without_mag),
                    ("vqf 6D", "vqf", {}, without_mag)):
                result = _quiet(track, recording, lengths["upper_arm_length"],
                                lengths["forearm_length"], method, **options)
                rows.append({"arm": "right", "fs": fs, "seed": seed, "method": label,
                             **_scored(result, session.truth)})
    rows.sort(key=lambda r: r["arm"] == "left")  # right arm first, as before
    return pd.DataFrame(rows).groupby(["arm", "fs", "method"], sort=False)[
        ["wrist", "elbow", "shoulder", "flexion", "rotation"]].mean().reset_index()


def optical_scores(seeds: int) -> pd.DataFrame:
    """The paper's scoring: the optical tests (reaching, shrugging, rotation) validated
    against the simulated optical markers (sync, rigid alignment, joint centres from the
    markers), ideal and realistic profiles, armtrack, armtrack with an axes calibration
    (on the subject's rotation recording, the same straps; the default where it is
    refused), plain VQF and zhou2008 (the paper's protocol, λ from a separate still-shoulder
    session), 25 Hz."""
    from armtrack.io.markers import from_recording
    from armtrack.simulate import Realism
    from armtrack.validation.validate import validate

    rows = []
    lambdas = {"ideal": {}, "realistic": {}}
    axes = {"ideal": {}, "realistic": {}}
    upper = {"ideal": {}, "realistic": {}}
    for profile in ("ideal", "realistic"):
        for task in ("reaching", "shrugging", "rotation"):
            for seed in range(seeds):
                geometry = random_geometry(np.random.default_rng(1000 + seed))
                session = _quiet(simulate_task, task, geometry, fs=25.0, seed=seed,
                                 realism=Realism.profile(profile),
                                 side=MATRIX_SIDES[seed % 2])
                lengths = session.info["measured_lengths_m"]
                optical = from_recording(session.optical)
                if seed not in lambdas[profile]:
                    cal = _quiet(simulate_task, "lambdacal", geometry, fs=25.0, seed=500 + seed,
                                 optical=False, realism=Realism.profile(profile))
                    c = cal.info["measured_lengths_m"]
                    lambdas[profile][seed] = _subject_lambda(
                        cal, (c["upper_arm_length"], c["forearm_length"]))[0]
                    rotation = _quiet(simulate_task, AXES_TASK, geometry, fs=25.0, seed=seed,
                                      optical=False, realism=Realism.profile(profile),
                                      side=MATRIX_SIDES[seed % 2])
                    axes[profile][seed] = _axes_or_none(rotation)
                    humeral = _quiet(simulate_task, HUMERAL_TASK, geometry, fs=25.0, seed=seed,
                                     optical=False, realism=Realism.profile(profile),
                                     side=MATRIX_SIDES[seed % 2])
                    upper[profile][seed] = _axes_with_upper_arm(axes[profile][seed], humeral)
                for method in ("armtrack", AXES_METHOD, AXES_UPPER_METHOD, "vqf", "zhou2008"):
                    options = ({"shoulder_mode": paper_mode(task),
                                "lambda_calibration": lambdas[profile][seed]}
                               if method == "zhou2008" else {})
                    if method == AXES_METHOD:
                        options = {"axes_calibration": axes[profile][seed]}
                    if method == AXES_UPPER_METHOD:
                        options = {"axes_calibration": upper[profile][seed]}
                    calibrated = method in (AXES_METHOD, AXES_UPPER_METHOD)
                    result = _quiet(track, session.imu, lengths["upper_arm_length"],
                                    lengths["forearm_length"],
                                    "armtrack" if calibrated else method, **options)
                    check = _quiet(validate, result, optical, test=task)
                    row = {"profile": profile, "task": task, "seed": seed, "method": method,
                           "refused": calibrated and axes[profile][seed] is None,
                           "upper_refused": method == AXES_UPPER_METHOD and (
                               upper[profile][seed] is None
                               or upper[profile][seed].upper_arm_axis is None)}
                    for _, r in check.positions.iterrows():
                        row[r.Location.lower()] = 100 * r.RMS
                    for _, r in check.angles.iterrows():
                        row[r.Quantity.replace(" ", "_")] = r.RMS
                    rows.append(row)
    return pd.DataFrame(rows)


def realism_matrix(seeds: int, rates=(25.0, 100.0),
                   realistic_seeds: int | None = None) -> pd.DataFrame:
    """Each task under the ideal and the realistic profile, and reaching (continuous
    shrugging) under each effect alone: armtrack (default), plain VQF + kinematics and
    zhou2008 (the paper's protocol: λ from a separate still-shoulder session of the same
    subject and condition where the shoulder moves, held fixed elsewhere), at each rate,
    against the truth, with the lengths a tape measure gives.  ``realistic_seeds``: seeds
    of the realistic rows, the targets' (``seeds`` by default; the first ``seeds`` of them
    are the other rows' seeds)."""
    from armtrack.simulate import EFFECTS

    conditions = [("ideal", task) for task in REALISM_TASKS]
    conditions += [("realistic", task) for task in REALISM_TASKS]
    conditions += [(effect, "reaching") for effect in EFFECTS
                   if effect != "continuous_shrugs"]
    conditions += [("continuous_shrugs", "shrugging")]
    rows = []
    for fs in rates:
        for condition, task in conditions:
            realism = _condition_realism(condition)
            count = realistic_seeds if condition == "realistic" and realistic_seeds else seeds
            for seed in range(count):
                geometry, session = _matrix_session(task, fs, seed, realism)
                lengths = session.info["measured_lengths_m"]
                for method in ("armtrack", "vqf", "zhou2008"):
                    options = {}
                    if method == "zhou2008":
                        options["shoulder_mode"] = paper_mode(task)
                        if options["shoulder_mode"] == "lambda":
                            cal = _quiet(simulate_task, "lambdacal", geometry, fs=fs,
                                         seed=500 + seed, optical=False, realism=realism)
                            c = cal.info["measured_lengths_m"]
                            options["lambda_calibration"] = _subject_lambda(
                                cal, (c["upper_arm_length"], c["forearm_length"]), fs=fs)[0]
                    result = _quiet(track, session.imu, lengths["upper_arm_length"],
                                    lengths["forearm_length"], method, **options)
                    rows.append({"fs": fs, "condition": condition, "task": task,
                                 "seed": seed, "arm": MATRIX_SIDES[seed % 2], "method": method,
                                 **_scored(result, session.truth)})
    return pd.DataFrame(rows)


REALISM_TASKS = ("reaching", "shrugging", "rotation", "circle", "rectangle")


#: the matrix's arms by seed: odd seeds are left arms (the mirror images of the right arms
#: those seeds would give; half of the patients' affected arms are left arms)
MATRIX_SIDES = ("right", "left")


def _matrix_session(task: str, fs: float, seed: int, realism,
                    simulation_seed: int | None = None):
    """The robustness matrix's session of ``seed``: its subject (geometry and mounting
    drawn with seed 1000 + ``seed``) and arm (:data:`MATRIX_SIDES`), no optical markers,
    simulated with ``simulation_seed`` (default ``seed``: another one mounts the sensors
    anew and records another session of the same subject); returns
    ``(geometry, session)``."""
    geometry = random_geometry(np.random.default_rng(1000 + seed))
    return geometry, _quiet(simulate_task, task, geometry, fs=fs,
                            seed=seed if simulation_seed is None else simulation_seed,
                            optical=False, duration=DURATION.get(task), realism=realism,
                            side=MATRIX_SIDES[seed % 2])


def _condition_realism(condition: str):
    """The :class:`~armtrack.simulate.Realism` of a matrix condition: a profile (``ideal``,
    ``realistic``) or one effect alone."""
    from armtrack.simulate import Realism

    return (Realism.profile(condition) if condition in ("ideal", "realistic")
            else Realism.only(condition))


#: the tasks of the left-one-out table (reaching with protraction, continuous shrugs, and a
#: task whose elbow axes the default refuses)
ABLATION_TASKS = ("reaching", "shrugging", "circle")


def ablation(seeds: int, fs: float = 25.0) -> pd.DataFrame:
    """The realistic profile, and it with one effect left out at a time: armtrack and plain
    VQF + kinematics on :data:`ABLATION_TASKS`, against the truth, seeds and subjects as in
    :func:`realism_matrix` (its realistic rows on the same seeds are the first row)."""
    from armtrack.simulate import EFFECTS, Realism

    rows = []
    for task in ABLATION_TASKS:
        for left_out in (None, *EFFECTS):
            realism = Realism(**{effect: effect != left_out for effect in EFFECTS})
            for seed in range(seeds):
                _, session = _matrix_session(task, fs, seed, realism)
                lengths = session.info["measured_lengths_m"]
                for method in ("armtrack", "vqf"):
                    result = _quiet(track, session.imu, lengths["upper_arm_length"],
                                    lengths["forearm_length"], method)
                    rows.append({"task": task, "left_out": left_out or "(none)",
                                 "seed": seed, "method": method,
                                 **_scored(result, session.truth)})
    return pd.DataFrame(rows)


#: the task whose recording calibrates the elbow's axes for the others of its subject
AXES_TASK = "rotation"
AXES_METHOD = "armtrack, axes calibration"
#: the shoulder's internal/external rotation test, which adds the upper arm's long axis
HUMERAL_TASK = "humeralrotation"
AXES_UPPER_METHOD = "armtrack, axes + upper-arm calibration"


def _axes_or_none(session):
    """The axes calibration of a simulated session, or None where it is refused (the user
    then tracks without one)."""
    try:
        return _quiet(calibrate_axes, session.imu)
    except ArmtrackError:
        return None

def _upper_arm_axis_errors(session, calibration) -> tuple[float, float]:
    """deg: how far the calibration's upper-arm axis, and the sensor's x axis, lie from the
    humerus's long axis in the sensor's frame (a right arm's session; NaN for a left arm or
    without the axis)."""
    from armtrack.simulate import SensorMount

    if session.info["side"] != "right" or calibration is None or \
            calibration.upper_arm_axis is None:
        return float("nan"), float("nan")
    mount = SensorMount(**session.info["geometry"]["upper_arm_sensor"])
    bone = mount.segment_from_sensor().T @ np.array([1.0, 0.0, 0.0])
    return tuple(float(np.rad2deg(np.arccos(np.clip(np.asarray(axis) @ bone, -1.0, 1.0))))
                 for axis in (calibration.upper_arm_axis, [1.0, 0.0, 0.0]))


def _axes_with_upper_arm(elbow_only, humeral, found=None):
    """The elbow's axes calibration ``elbow_only`` with the upper arm's axis from
    ``humeral`` (a humeral rotation session of the same straps; ``found``, its
    :func:`upper_arm_axis_of` unchecked, where already at hand): what ``calibrate-axes
    --humeral-rotation`` gives, the elbow's fit not made again.  Where the upper arm's
    part is refused, the elbow's alone, as a user would go on; None where both are."""
    if elbow_only is None:
        return None
    if found is None:
        found = _quiet(upper_arm_axis_of, humeral.imu, side=elbow_only.side, checked=False)
    if found.refusal():
        return elbow_only
    return elbow_only.with_upper_arm_axis(found, str(humeral.imu.path or "recording"))


def axes_calibration_table(seeds: int, rates=(25.0, 100.0)) -> pd.DataFrame:
    """The robustness matrix's subjects (seeds 0 to ``seeds`` - 1, straps as in every task
    of a seed) with the protocol of an axes calibration: ``armtrack calibrate-axes`` on the
    subject's forearm rotation test, then each task tracked with it (``armtrack, axes
    calibration``; where the calibration is refused, the default, as a user would go on),
    beside the default and plain VQF, both profiles, against the truth."""
    from armtrack.simulate import Realism

    rows = []
    for fs in rates:
        for profile in ("ideal", "realistic"):
            realism = Realism.profile(profile)
            for seed in range(seeds):
                _, cal = _matrix_session(AXES_TASK, fs, seed, realism)
                axes = _axes_or_none(cal)
                upper = _axes_with_upper_arm(axes, _matrix_session(HUMERAL_TASK, fs, seed,
                                                                   realism)[1])
                found, sensor_x = _upper_arm_axis_errors(cal, upper)
                for task in REALISM_TASKS:
                    _, session = _matrix_session(task, fs, seed, realism)
                    lengths = session.info["measured_lengths_m"]
                    for label, method, given in (("armtrack", "armtrack", None),
                                                 (AXES_METHOD, "armtrack", axes),
                                                 (AXES_UPPER_METHOD, "armtrack", upper),
                                                 ("vqf", "vqf", None)):
                        result = _quiet(track, session.imu, lengths["upper_arm_length"],
                                        lengths["forearm_length"], method,
                                        axes_calibration=given)
                        rows.append({"fs": fs, "profile": profile, "task": task, "seed": seed,
                                     "method": label, "calibrated": axes is not None,
                                     "upper_arm_calibrated": upper is not None
                                     and upper.upper_arm_axis is not None,
                                     "upper_axis_error": found, "sensor_x_error": sensor_x,
                                     "alignment": result.info.alignment,
                                     **_scored(result, session.truth)})
    return pd.DataFrame(rows)


def upper_arm_length_from_motion(recording, fs: float) -> float:
    """The upper arm's length, m, as the sensors' accelerations alone would give it (tried
    for the default, not built): the shoulder-to-elbow line of the sensors' levers
    (:func:`armtrack.tracking.lever_arms.fit_sensor_levers`, Seel et al. 2012: the upper-arm
    sensor about a still shoulder and the elbow's relation between the two sensors, in
    :data:`~armtrack.tracking.lever_arms.LEVER_BAND`), with each sensor's offline VQF
    orientation; the length is its x (bone) component."""
    upper, fore = (recording.points[name] for name in ("upper_arm", "forearm"))
    quats = [orientation.vqf_orientation(point.gyr, point.acc, point.mag, fs)["quat"]
             for point in (upper, fore)]
    levers = lever_arms.fit_sensor_levers(*quats, upper.acc, fore.acc, upper.gyr, fore.gyr,
                                          fs, int(2 * fs))  # the 2-s static start
    return float("nan") if levers is None else float(levers.shoulder_to_elbow[0])


#: (profile or effect, rate) of the length table
LENGTH_CASES = (("ideal", 100.0), ("soft_tissue", 100.0), ("protraction", 100.0),
                ("realistic", 100.0), ("realistic", 25.0))


def length_table(seeds: int, task: str = "reaching") -> pd.DataFrame:
    """The upper arm's length from the motion (:func:`upper_arm_length_from_motion`) and
    from the tape (participants.tsv), against the truth, on the matrix's ``task`` sessions
    (seeds 0 to ``seeds`` - 1) in :data:`LENGTH_CASES`."""
    rows = []
    for condition, fs in LENGTH_CASES:
        realism = _condition_realism(condition)
        for seed in range(seeds):
            _, session = _matrix_session(task, fs, seed, realism)
            true = session.info["geometry"]["upper_arm_length"]
            rows.append({"condition": condition, "fs": fs, "seed": seed, "true": true,
                         "tape": session.info["measured_lengths_m"]["upper_arm_length"],
                         "motion": upper_arm_length_from_motion(session.imu, fs)})
    return pd.DataFrame(rows)


def _length_report(table: pd.DataFrame) -> list[str]:
    seeds = table.seed.nunique()
    lines = ["", "## The upper arm's length from the motion (tried, not built)", "",
             f"Reaching, the matrix's subjects (seeds 0-{seeds - 1}, odd seeds left arms): "
             "the upper arm's length as the accelerations alone give it "
             "(`upper_arm_length_from_motion` of tests/bench/run_benchmarks.py: the "
             "shoulder-to-elbow line of `armtrack.tracking.lever_arms.fit_sensor_levers`, "
             "least squares in the band "
             f"{lever_arms.LEVER_BAND[0]:g}-{lever_arms.LEVER_BAND[1]:g} Hz of the upper-arm "
             "sensor about a still shoulder and of the elbow's relation between the two sensors, Seel et al. "
             "2012, with the default's priors and accelerometer residues), against the "
             "truth, beside the tape's (participants.tsv; `length_error`: "
             "about 1 cm S.D.). Error of the length, cm.", "",
             "| condition | fs (Hz) | from the motion: RMS | mean | from the tape: RMS |",
             "|---|---|---|---|---|"]
    for (condition, fs), part in table.groupby(["condition", "fs"], sort=False):
        motion, tape = (100 * (part[k] - part.true) for k in ("motion", "tape"))
        lines.append(f"| {condition} | {fs:.0f} | {_fmt(np.sqrt(np.mean(motion ** 2)))} | "
                     f"{motion.mean():+.2f} | {_fmt(np.sqrt(np.mean(tape ** 2)))} |")
    lines += ["", "A shoulder that moves along the upper arm's own direction accelerates the "
              "sensors as a longer upper arm would (the shoulder's path `c u`, with `u` "
              "the humerus's direction, is the sensors' `r_u` and the elbow moved by `c` "
              "along the bone), and the scapula's protraction with each reach is partly "
              "that: the fit reads it as length (its bias with the protraction alone), and "
              "nothing the two sensors record tells the two apart. So the default keeps the "
              "tape's lengths."]
    return lines


#: the conditions of the shoulder-during-reaching table: the idealised profile, the
#: scapula's protraction alone, the effects that give the rotation terms an error with the
#: shoulder still, and all of them
SHOULDER_REACH_CONDITIONS = ("ideal", "protraction", "mount_spread", "length_error",
                             "strap_tilt", "acc_calibration", "realistic")


def _rhythm_path(result) -> np.ndarray:
    """The shoulder path (N, 3), m, world frame, that the first stretch's fitted shoulder
    rhythm predicts (:func:`armtrack.tracking.shoulder.rhythm_prior`), whether or not it
    explained enough to be used.  A left arm's rhythm was fitted on its mirror image
    (:mod:`armtrack.core.mirror`), so it is applied there and its path mirrored back."""
    from armtrack.core.mirror import mirror_orientations, mirror_positions
    from armtrack.tracking.shoulder import rhythm_origin, rhythm_prior

    mirrored = result.info.side == "left"
    upper = mirror_orientations(result.upper_arm) if mirrored else result.upper_arm
    path = rhythm_prior(upper, rhythm_origin(upper, result.info.start_samples),
                        result.info.shoulder_fits[0].rhythm)
    return mirror_positions(path) if mirrored else path


def _with_shoulder(result, path: np.ndarray):
    """``result`` with the shoulder path (N, 3), m, in its world frame replaced by ``path``
    and the elbow and wrist moved with it (the chain hangs from the shoulder)."""
    shift = path - result.shoulder
    return replace(result, shoulder=path, elbow=result.elbow + shift,
                   wrist=result.wrist + shift)


def _true_shoulder_path(result, truth) -> np.ndarray:
    """The truth's shoulder path in ``result``'s world frame (N, 3), m, through the
    scorer's rigid alignment of the result on the truth (:func:`recording_errors`)."""
    joints = ("wrist", "elbow", "shoulder")
    rotation, translation = rigid_transform(
        np.vstack([getattr(result, j) for j in joints]),
        np.vstack([truth[[f"{j}_{a}" for a in "xyz"]].to_numpy() for j in joints]))
    return (truth[[f"shoulder_{a}" for a in "xyz"]].to_numpy() - translation) @ rotation


def shoulder_reach_table(seeds: int, fs: float = 25.0) -> pd.DataFrame:
    """The shoulder on the matrix's reaching sessions (seeds 0 to ``seeds`` - 1) under
    :data:`SHOULDER_REACH_CONDITIONS`, scored as the matrix scores it (cm, after one rigid
    alignment on the three joints): the default's path, the path its fitted shoulder
    rhythm predicts (used whatever it explains), the truth's path (what a perfect
    shoulder estimate would score, the arm's other errors as they are), and how much of
    the shoulder's acceleration the rhythm explains."""
    rows = []
    for condition in SHOULDER_REACH_CONDITIONS:
        realism = _condition_realism(condition)
        for seed in range(seeds):
            _, session = _matrix_session("reaching", fs, seed, realism)
            lengths = session.info["measured_lengths_m"]
            result = _quiet(track, session.imu, lengths["upper_arm_length"],
                            lengths["forearm_length"], "armtrack")
            scored = {name: _scored(_with_shoulder(result, path), session.truth)["shoulder"]
                      for name, path in (
                          ("default", result.shoulder), ("rhythm", _rhythm_path(result)),
                          ("truth", _true_shoulder_path(result, session.truth)))}
            rows.append({"condition": condition, "seed": seed, **scored,
                         "rhythm_fit": result.info.shoulder_fits[0].rhythm.fit,
                         "mode": result.info.shoulder_fits[0].mode})
    return pd.DataFrame(rows)


def _shoulder_reach_report(table: pd.DataFrame, fs: float = 25.0) -> list[str]:
    seeds = table.seed.nunique()
    lines = ["", "## The shoulder during reaching: what its acceleration tells (tried, not "
             "built)", "",
             f"Reaching, the matrix's subjects (seeds 0-{seeds - 1}, odd seeds left arms), "
             f"{fs:.0f} Hz, the lengths from participants.tsv; the shoulder's RMS error as the "
             "robustness matrix scores it (cm, after one rigid alignment on the wrist, elbow "
             "and shoulder). `default`: armtrack's smoother; `rhythm`: the path the shoulder "
             "rhythm fitted to the recording predicts (the shoulder's displacement linear in "
             "the upper arm's direction, `armtrack.tracking.shoulder.ShoulderRhythm`), taken "
             "whatever it explains; `truth`: the true shoulder path put in its place, the "
             "arm's other errors as they are (what a perfect shoulder estimate would score); "
             "`explained`: median fraction of the shoulder's band-passed acceleration the "
             "rhythm explains (the smoother follows it from 50 %). (This section: "
             "`rb._shoulder_reach_report(rb.shoulder_reach_table(10))` of "
             "tests/bench/run_benchmarks.py.)", "",
             "| condition | default | rhythm | truth | explained | shoulder held still |",
             "|---|---|---|---|---|---|"]
    for condition, part in table.groupby("condition", sort=False):
        lines.append(f"| {condition} | {_fmt(part['default'].mean())} | "
                     f"{_fmt(part['rhythm'].mean())} | {_fmt(part['truth'].mean())} | "
                     f"{100 * part.rhythm_fit.median():.0f} % | "
                     f"{int((part['mode'] == 'held still').sum())} of {len(part)} |")
    mean = table.groupby("condition", sort=False)[["default", "rhythm", "truth"]].mean()
    alone = mean.loc[[c for c in SHOULDER_REACH_CONDITIONS[2:-1] if c in mean.index],
                     "rhythm"]
    lines += ["", "With the scapula's protraction alone the rhythm fitted to the accelerations "
              f"follows it ({_fmt(mean.loc['protraction', 'rhythm'])} cm against "
              f"{_fmt(mean.loc['protraction', 'default'])} cm held still, "
              f"{_fmt(mean.loc['ideal', 'rhythm'])} cm its noise with the shoulder still). "
              "With the shoulder still, each of these errors alone (the sensors' "
              "places, the tape's lengths, the straps' tilt, the accelerometers' "
              "calibration) makes it invent "
              f"{_fmt(alone.min())}-{_fmt(alone.max())} cm of movement, and with all of them "
              f"it scores {_fmt(mean.loc['realistic', 'rhythm'])} cm against the default's "
              f"{_fmt(mean.loc['realistic', 'default'])}. A perfect shoulder estimate would "
              f"score {_fmt(mean.loc['realistic', 'truth'])} cm there: the arm's other errors "
              "leave room for the 0.5-cm target. What stops it: the scapula protracts and "
              "rises as the arm comes forward and up, nearly along the change of the upper "
              "arm's own direction `u`, and a shoulder that moves by `c (u - u0)` moves both "
              "sensors as an upper arm longer by `c` would (the two differ by a constant, "
              "which no accelerometer feels), with the same orientations. The tape's length "
              "is about 1 cm off and the sensor's place on the bone unknown within 2-6 cm of "
              "the elbow, against a protraction of 2-3 cm, so nothing the two sensors record "
              "tells that part of the movement from a lever arm's error; the straps' tilt and "
              "the accelerometers' calibration add movement of their own. The default holds "
              "the shoulder still where the rhythm explains too little (every session here), "
              "and the target is missed as measured."]
    return lines


#: the tasks and profiles of the upper-arm-axis table (the matrix's)
LEVER_TASKS = REALISM_TASKS
LEVER_PROFILES = ("ideal", "realistic")


def lever_axis_table(seeds: int, rates=(25.0, 100.0)) -> pd.DataFrame:
    """The upper arm's long axis within the flexion plane as the default finds it from the
    accelerations (:mod:`armtrack.tracking.lever_arms`) on the matrix's subjects as right
    arms (seeds 0 to ``seeds`` - 1; a left arm's is its mirror image's, tested): the in-plane
    angle (deg, about the true flexion axis) from the humerus's true axis of the sensor's x
    axis, of the turn found and of the axis used, and the session's flexion error."""
    from armtrack.simulate import SensorMount

    rows = []
    for fs in rates:
        for profile in LEVER_PROFILES:
            realism = _condition_realism(profile)
            for task in LEVER_TASKS:
                for seed in range(seeds):
                    geometry = random_geometry(np.random.default_rng(1000 + seed))
                    session = _quiet(simulate_task, task, geometry, fs=fs, seed=seed,
                                     optical=False, duration=DURATION.get(task),
                                     realism=realism, side="right")
                    lengths = session.info["measured_lengths_m"]
                    result = _quiet(track, session.imu, lengths["upper_arm_length"],
                                    lengths["forearm_length"])
                    mount = SensorMount(**session.info["geometry"]["upper_arm_sensor"])
                    to_sensor = mount.segment_from_sensor().T
                    bone, flexion_axis = to_sensor @ [1.0, 0.0, 0.0], to_sensor @ [0.0, 0.0, 1.0]
                    lever = result.info.upper_arm_lever
                    sensor_x = _in_plane_angle(np.array([1.0, 0.0, 0.0]), bone, flexion_axis)
                    found = (sensor_x + float(np.rad2deg(lever.turn))
                             if lever is not None else float("nan"))
                    used = (_in_plane_angle(lever.axis, bone, flexion_axis)
                            if lever is not None else sensor_x)
                    rows.append({"fs": fs, "profile": profile, "task": task, "seed": seed,
                                 "sensor_x": sensor_x, "found": found, "used": used,
                                 "taken": result.info.upper_arm_axis == "accelerations",
                                 "refused": "" if lever is None else lever.refused,
                                 "flexion": _scored(result, session.truth)["flexion"]})
    return pd.DataFrame(rows)


def _rms(values) -> float:
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(values ** 2))) if len(values) else float("nan")


def _lever_report(table: pd.DataFrame) -> list[str]:
    seeds = table.seed.nunique()
    lines = ["", "## The upper arm's axis from the accelerations", "",
             f"The robustness matrix's subjects as right arms (seeds 0-{seeds - 1}), both "
             "profiles, lengths from participants.tsv: where the upper arm points within the "
             "plane the elbow flexes in (what the elbow's motion cannot show, and a strap's "
             "tilt offsets flexion by), as the default finds it from the sensors' "
             "accelerations (`armtrack.tracking.lever_arms`: the shoulder-to-elbow line of the "
             "lever arms, Seel et al. 2012). In-plane angle from the humerus's true axis "
             "(deg RMS over the subjects): the sensor's x axis (the strap's tilt), the line "
             "found (every fit, taken or not), the axis used (the line shrunk towards the "
             "sensor's x axis by two standard errors, or that axis where refused); `taken`: "
             "sessions whose axis was turned; flexion RMS (deg, against the truth). (This "
             "section: `rb._lever_report(rb.lever_axis_table(10))` of "
             "tests/bench/run_benchmarks.py.)", "",
             "| fs (Hz) | profile | task | sensor x axis | line found | axis used | taken | "
             "flexion |", "|---|---|---|---|---|---|---|---|"]
    for (fs, profile, task), part in table.groupby(["fs", "profile", "task"], sort=False):
        lines.append(f"| {fs:.0f} | {profile} | {task} | {_fmt(_rms(part.sensor_x))} | "
                     f"{_fmt(_rms(part.found))} | {_fmt(_rms(part.used))} | "
                     f"{int(part.taken.sum())} of {len(part)} | {_fmt(part.flexion.mean())} |")
    refusals = table[~table.taken & (table.refused != "")]
    reasons = refusals.refused.str.extract(
        r"(hardly swings|shoulder moved|points away|no lever|lies)", expand=False).replace(
        {"hardly swings": "the upper arm hardly swings", "shoulder moved": "too long",
         "lies": "beyond a strap's reach", "no lever": "no fit"})
    shrunk = int((~table.taken & (table.refused == "")).sum())
    lines += ["", f"Not taken, of {len(table)} sessions: "
              + ", ".join(f"{reason} {count}" for reason, count in
                          reasons.value_counts().items())
              + f", shrunk to the sensor's x axis {shrunk} (a line within two standard "
              "errors of it). The arm hanging (shrugs, the forearm rotation test) fixes "
              "nothing; a line longer than the tape's upper arm by a quarter (a shoulder that "
              "moves with the trunk) is refused (IMUs from the real racing markers: 0.42 m "
              "against 0.22)."]
    return lines


class _Recorded:
    """``function``, keeping the arguments and the result of its last call (what the
    pipeline handed one of its stages and got back), for :func:`unittest.mock.patch`."""

    def __init__(self, function):
        self.function, self.args, self.kwargs, self.result = function, None, None, None

    def __call__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs
        self.result = self.function(*args, **kwargs)
        return self.result


#: the tasks of the forearm's axis table: the elbow bends and the forearm does not turn
#: about its own axis (where it turns, the elbow's fit shows the forearm's axis)
FOREARM_AXIS_TASKS = ("reaching", "circle", "rectangle")
#: m, the forearm sensor's distance from the forearm's axis, along its z axis (the skin's
#: normal), taken as known (the distal forearm's radius and the sensor's half height: 3-5
#: cm), and its S.D.
FOREARM_SKIN_OFFSET, FOREARM_SKIN_OFFSET_SD = 0.04, 0.01


def _true_forearm_axes(session) -> tuple[np.ndarray, np.ndarray]:
    """The forearm's true long axis and flexion axis in its sensor's frame (unit vectors):
    the wrist from the elbow, and the normal of the two bones' plane, in the sensor's true
    orientation, averaged over the rows flexed by more than 30 deg."""
    from armtrack.core.rotations import quat_matrix

    truth = session.truth
    rotation = quat_matrix(truth[[f"forearm_q{c}" for c in "wxyz"]].to_numpy())
    wrist, elbow, shoulder = (truth[[f"{joint}_{c}" for c in "xyz"]].to_numpy()
                              for joint in ("wrist", "elbow", "shoulder"))
    bent = truth.elbow_flexion.to_numpy() > 30.0
    forearm, upper = wrist - elbow, elbow - shoulder
    normal = np.cross(upper[bent], forearm[bent])

    def in_sensor(vectors, rows):
        unit = vectors / np.linalg.norm(vectors, axis=1)[:, None]
        mean = np.einsum("nji,nj->ni", rotation[rows], unit).mean(axis=0)
        return mean / np.linalg.norm(mean)

    return in_sensor(forearm, slice(None)), in_sensor(normal, bent)


def forearm_axis_table(seeds: int, fs: float = 25.0) -> pd.DataFrame:
    """The forearm's long axis within the flexion plane (what offsets flexion by a
    constant), right arms (seeds 0 to ``seeds`` - 1), both profiles: the sensor's x axis,
    the default's axis, and the forearm's lever from the accelerations
    (:func:`~armtrack.tracking.lever_arms.fit_sensor_levers`, the skin's offset
    :data:`FOREARM_SKIN_OFFSET` taken off along the sensor's z axis), used as the upper
    arm's line is (:func:`~armtrack.tracking.lever_arms.in_plane_axis`'s checks and soft
    threshold, its standard error with the skin offset's and, where the elbow's fit is used,
    combined with the fitted pronation axis's); in-plane angles from the true axis, deg."""
    from unittest import mock

    from armtrack.core.rotations import quat_matrix
    from armtrack.tracking import calibration

    x_axis, z_axis = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    rows = []
    for profile in LEVER_PROFILES:
        realism = _condition_realism(profile)
        for task in FOREARM_AXIS_TASKS:
            for seed in range(seeds):
                geometry = random_geometry(np.random.default_rng(1000 + seed))
                session = _quiet(simulate_task, task, geometry, fs=fs, seed=seed,
                                 optical=False, duration=DURATION.get(task), realism=realism,
                                 side="right")
                lengths = session.info["measured_lengths_m"]
                fit = _Recorded(lever_arms.fit_sensor_levers)
                align = _Recorded(calibration.align_to_elbow_axes)
                with mock.patch.object(lever_arms, "fit_sensor_levers", fit), \
                        mock.patch.object(calibration, "align_to_elbow_axes", align):
                    result = _quiet(track, session.imu, lengths["upper_arm_length"],
                                    lengths["forearm_length"])
                bone, flexion_axis = _true_forearm_axes(session)
                calib, levers = align.result, fit.result
                frame = (quat_matrix(calib.forearm_alignment)
                         if calib.forearm_alignment is not None else np.eye(3))
                used_axis, method_flexion_axis = frame[:, 0], frame[:, 2]
                line = levers.elbow_to_forearm_sensor - FOREARM_SKIN_OFFSET * z_axis
                # the line's in-plane turn from the axis used, about the method's own axes
                found = lever_arms.in_plane_turn(
                    line, levers.elbow_to_forearm_sensor_covariance
                    + FOREARM_SKIN_OFFSET_SD**2 * np.outer(z_axis, z_axis),
                    method_flexion_axis, used_axis)
                turn, sd = found.turn, found.sd
                axes = calib.axes
                if (axes is not None and axes.plausible
                        and axes.pronation_axis_covariance is not None):
                    fitted_sd = float(np.sqrt(found.across @ axes.pronation_axis_covariance
                                              @ found.across))
                    weight = fitted_sd**2 / (fitted_sd**2 + sd**2)
                    turn, sd = weight * turn, float(np.sqrt(weight) * sd)
                taken = (found.along_length > 0 and sd <= lever_arms.MAX_TURN_SD
                         and abs(turn) <= lever_arms.MAX_TURN)
                shrunk = lever_arms.shrunk_turn(turn, sd) if taken else 0.0
                thresholded = found.turned(shrunk)
                rows.append({"profile": profile, "task": task, "seed": seed,
                             "sensor_x": _in_plane_angle(x_axis, bone, flexion_axis),
                             "used": _in_plane_angle(used_axis, bone, flexion_axis),
                             "line": _in_plane_angle(line, bone, flexion_axis),
                             "line_sd": float(np.rad2deg(sd)), "taken": bool(shrunk != 0.0),
                             "thresholded": _in_plane_angle(thresholded, bone, flexion_axis),
                             "flexion": _scored(result, session.truth)["flexion"]})
    return pd.DataFrame(rows)


def _forearm_axis_report(table: pd.DataFrame) -> list[str]:
    seeds = table.seed.nunique()
    lines = ["", "## The forearm's axis from the accelerations (tried, not built)", "",
             f"The robustness matrix's subjects as right arms (seeds 0-{seeds - 1}), 25 Hz, "
             "the tasks where the elbow bends and the forearm does not turn about its own "
             "axis (where it turns, the elbow's fit finds that axis: the forearm rotation "
             "test). Where the forearm points within the plane the elbow flexes in, in its "
             "sensor's frame (a strap's tilt there offsets flexion by a constant, as the upper "
             "arm's does), as angles from the forearm's true axis (deg RMS over the "
             "subjects): the sensor's x axis (the strap's tilt); the axis the default uses "
             "(the fitted pronation axis, or the sensor's x axis where the fit is refused); "
             "the forearm's lever from the elbow (`lever_arms.fit_sensor_levers`, the "
             f"sensor's skin offset of {100 * FOREARM_SKIN_OFFSET:.0f} cm taken off along its "
             f"z axis), with its median standard error (the fit's and the offset's "
             f"{100 * FOREARM_SKIN_OFFSET_SD:.0f} cm S.D.); and that line used as the "
             "default uses the upper arm's (the same checks and soft threshold; combined "
             "with the fitted pronation axis where the fit is used): sessions turned, and "
             "the axis that gives. Flexion: the default's RMS (deg, against the truth). "
             "(This section: `rb._forearm_axis_report(rb.forearm_axis_table(10))` of "
             "tests/bench/run_benchmarks.py.)", "",
             "| profile | task | sensor x axis | axis used | lever's line | its S.E. | "
             "turned | axis so turned | flexion |", "|---|---|---|---|---|---|---|---|---|"]
    for (profile, task), part in table.groupby(["profile", "task"], sort=False):
        lines.append(f"| {profile} | {task} | {_fmt(_rms(part.sensor_x))} | "
                     f"{_fmt(_rms(part.used))} | {_fmt(_rms(part.line))} | "
                     f"{_fmt(part.line_sd.median())} | {int(part.taken.sum())} of {len(part)} "
                     f"| {_fmt(_rms(part.thresholded))} | {_fmt(part.flexion.mean())} |")
    return lines


#: (condition, task) of the skin-lag table: the humerus turns under a bent elbow
LAG_CASES = tuple((condition, task) for condition in ("soft_tissue", "field_gradient",
                                                      "realistic")
                  for task in ("circle", "rectangle"))


def _with_lag_axes(checked):
    """``elbow_axes.checked_elbow_axes`` whose axes are those fitted with the skin's lag
    (the fit :func:`~armtrack.tracking.elbow_axes.checked_elbow_axes` measures the lag with),
    taken wherever they stay within the fit's plausible spread of the assumed axes."""
    from dataclasses import replace

    from armtrack.tracking import elbow_axes

    def lag_axes(upper, fore, flexion_prior, pronation_prior, fs, **options):
        axes = checked(upper, fore, flexion_prior, pronation_prior, fs, **options)
        twist = options.get("upper_arm_twist")
        if twist is None or not axes.skin_twist:
            return axes
        lag = elbow_axes.fit_elbow_axes(upper, fore, flexion_prior, pronation_prior, fs,
                                        heading_spread=elbow_axes.HEADING_SPREAD,
                                        upper_arm_twist=twist)
        limit = elbow_axes.PLAUSIBLE_SPREADS * elbow_axes.PRIOR_SPREAD
        if max(lag.flexion_change, lag.pronation_change) > limit:
            return axes
        return replace(lag, plausible=True, refused="", prior_residual=axes.prior_residual,
                       halves_disagree=axes.halves_disagree, halves_apart=axes.halves_apart)

    return lag_axes


def _without_lag_axis(checked):
    """``elbow_axes.checked_elbow_axes`` without the flexion axis of its fit with the skin's
    lag (the rolls' frames wherever the fit is refused: the default before it)."""
    from dataclasses import replace

    def rolls(*args, **options):
        return replace(checked(*args, **options), lag_flexion_axis=None)

    return rolls


def lag_axes_table(seeds: int, fs: float = 25.0) -> pd.DataFrame:
    """The elbow's axes where the humerus turns under a bent elbow (circles, rectangles),
    right arms (seeds 0 to ``seeds`` - 1): each axis's angle from the truth (deg) as assumed
    (the rolls'), as fitted (the default's check), and fitted with the skin's lag, from the
    default's VQF orientations and from the simulation's true sensor orientations (the same
    assumed axes); and the session tracked by the default (the lag fit's flexion axis), by
    the default with the rolls' frames instead, with all of the lag fit's axes and heading,
    and by plain VQF."""
    from unittest import mock

    from armtrack.simulate import SensorMount
    from armtrack.tracking import calibration, elbow_axes

    rows = []
    for condition, task in LAG_CASES:
        realism = _condition_realism(condition)
        for seed in range(seeds):
            geometry = random_geometry(np.random.default_rng(1000 + seed))
            session = _quiet(simulate_task, task, geometry, fs=fs, seed=seed, optical=False,
                             duration=DURATION.get(task), realism=realism, side="right")
            lengths = (session.info["measured_lengths_m"]["upper_arm_length"],
                       session.info["measured_lengths_m"]["forearm_length"])
            checked = _Recorded(elbow_axes.checked_elbow_axes)
            with mock.patch.object(elbow_axes, "checked_elbow_axes", checked):
                default = _quiet(track, session.imu, *lengths)
            with mock.patch.object(elbow_axes, "checked_elbow_axes",
                                   _with_lag_axes(elbow_axes.checked_elbow_axes)):
                lagged = _quiet(track, session.imu, *lengths)
            with mock.patch.object(elbow_axes, "checked_elbow_axes",
                                   _without_lag_axis(elbow_axes.checked_elbow_axes)):
                rolled = _quiet(track, session.imu, *lengths)
            plain = _quiet(track, session.imu, *lengths, method="vqf")
            (upper, fore, flexion_prior, pronation_prior, rate), options = (checked.args,
                                                                            checked.kwargs)
            mounts = [SensorMount(**session.info["geometry"][f"{name}_sensor"])
                      for name in ("upper_arm", "forearm")]
            flexion_axis = mounts[0].segment_from_sensor().T @ [0.0, 0.0, 1.0]
            pronation_axis = mounts[1].segment_from_sensor().T @ [1.0, 0.0, 0.0]
            truth = session.truth
            true_quats = [truth[[f"{name}_q{c}" for c in "wxyz"]].to_numpy()[:len(upper)]
                          for name in ("upper_arm", "forearm")]
            reference = true_quats[0][:int(2 * fs)].mean(axis=0)
            for source, (u, f, twist) in (
                    ("VQF", (upper, fore, options["upper_arm_twist"])),
                    ("true", (*true_quats, calibration.upper_arm_twist(
                        true_quats[0], reference / np.linalg.norm(reference))))):
                fits = {"fitted": elbow_axes.fit_elbow_axes(
                            u, f, flexion_prior, pronation_prior, rate,
                            heading_spread=elbow_axes.HEADING_SPREAD),
                        "with the lag": elbow_axes.fit_elbow_axes(
                            u, f, flexion_prior, pronation_prior, rate,
                            heading_spread=elbow_axes.HEADING_SPREAD, upper_arm_twist=twist)}
                row = {"condition": condition, "task": task, "seed": seed,
                       "orientations": source,
                       "flexion assumed": _angle_between_axes(flexion_prior, flexion_axis),
                       "pronation assumed": _angle_between_axes(pronation_prior, pronation_axis)}
                for label, fit in fits.items():
                    row[f"flexion {label}"] = _angle_between_axes(fit.flexion_axis, flexion_axis)
                    row[f"pronation {label}"] = _angle_between_axes(fit.pronation_axis, pronation_axis)
                for label, result in (("default", default), ("rolls", rolled),
                                      ("lag axes", lagged), ("vqf", plain)):
                    scored = _scored(result, truth)
                    for metric in ("wrist", "flexion", "rotation"):
                        row[f"{label} {metric}"] = scored[metric]
                rows.append(row)
    return pd.DataFrame(rows)


def _lag_axes_report(table: pd.DataFrame) -> list[str]:
    seeds = table.seed.nunique()
    lines = ["", "## The elbow's axes with the skin's lag fitted", "",
             f"Circles and rectangles, the robustness matrix's subjects as right arms (seeds "
             f"0-{seeds - 1}), 25 Hz, with the upper arm's skin lagging its humerus "
             "(`soft_tissue`), the room's field gradient (`field_gradient`) and every effect "
             "(`realistic`). The elbow's fit is refused there (where the skin lags, its axes "
             "20-30 deg off); `armtrack.tracking.elbow_axes` fits the skin's lag with the axes, and "
             "where the lag is shown and that fit stays within the plausible spread the "
             "default takes its flexion axis for the upper arm's frame (the forearm's long "
             "axis its sensor's x axis; `SegmentFrames`: `flexion axis with the skin's lag`). "
             "Here each axis's angle from the truth "
             "(deg RMS; flexion axis in the upper-arm sensor's frame, pronation axis in the "
             "forearm's): as assumed (the rolls'), as fitted, and fitted with the lag, from "
             "the default's VQF orientations and from the simulation's true sensor "
             "orientations (the same assumed axes). Then the sessions tracked (mean RMS, cm "
             "and deg): the default; the rolls' frames in its place (the default before); "
             "all of the lag fit's axes and its heading taken (where within the fit's "
             "plausible spread: tried, not built); plain VQF. (This section: "
             "`rb._lag_axes_report(rb.lag_axes_table(10))` of tests/bench/run_benchmarks.py.)",
             "", "| condition | task | orientations | flexion axis: assumed / fitted / with "
             "the lag | pronation axis: assumed / fitted / with the lag |",
             "|---|---|---|---|---|"]
    for (condition, task, source), part in table.groupby(
            ["condition", "task", "orientations"], sort=False):
        cells = [" / ".join(_fmt(_rms(part[f"{axis} {label}"]))
                            for label in ("assumed", "fitted", "with the lag"))
                 for axis in ("flexion", "pronation")]
        lines.append(f"| {condition} | {task} | {source} | {cells[0]} | {cells[1]} |")
    lines += ["", "| condition | task | method | wrist | flexion | rotation |",
              "|---|---|---|---|---|---|"]
    tracked = table[table.orientations == "VQF"]
    for (condition, task), part in tracked.groupby(["condition", "task"], sort=False):
        for label, name in (("default", "armtrack"), ("rolls", "armtrack, the rolls' frames"),
                            ("lag axes", "armtrack, all the lag fit's axes"), ("vqf", "vqf")):
            lines.append(f"| {condition} | {task} | {name} | "
                         + " | ".join(_fmt(part[f"{label} {metric}"].mean())
                                      for metric in ("wrist", "flexion", "rotation")) + " |")
    return lines


#: the tasks of the constraint-misfit table (the matrix's, less shrugging: its elbow hardly
#: bends, where the constraint shows nothing)
MISFIT_TASKS = ("reaching", "rotation", "circle", "rectangle")
#: sessions (sensor rolls and noise) synthesised from the real racing markers
MISFIT_RACING_SEEDS = 3


def misfit_table(seeds: int, fs: float = 25.0) -> pd.DataFrame:
    """The tracking notebook's check of a recording's frames against its elbow
    (:func:`armtrack.tracking.kinematics.elbow_constraint_misfit`, RMS with the elbow bent
    by 20 deg or more) on the matrix's sessions (seeds 0 to ``seeds`` - 1), both profiles,
    beside the default's errors against the truth: whether it tells the better tracked
    recordings from the worse."""
    from armtrack.io.markers import read_markers
    from armtrack.simulate.from_markers import simulate_from_markers
    from armtrack.tracking.calibration import MIN_FLEXION_FOR_ROLL
    from armtrack.tracking.kinematics import elbow_constraint_misfit

    def row(task, condition, seed, session):
        lengths = session.info["measured_lengths_m"]
        result = _quiet(track, session.imu, lengths["upper_arm_length"],
                        lengths["forearm_length"], "armtrack")
        bent = result.elbow_flexion >= MIN_FLEXION_FOR_ROLL
        misfit = elbow_constraint_misfit(result.upper_arm, result.forearm)[bent]
        return {"task": task, "condition": condition, "seed": seed,
                "misfit": float(np.rad2deg(np.sqrt(np.mean(misfit ** 2)))),
                "alignment": result.info.alignment, **_scored(result, session.truth)}

    rows = [row(task, condition, seed,
                _matrix_session(task, fs, seed, _condition_realism(condition))[1])
            for task in MISFIT_TASKS for condition in ("ideal", "realistic")
            for seed in range(seeds)]
    racing = SHARED / "human-motion" / "kinematics_racing_full.c3d"
    if racing.exists():  # a real arm's motion: the IMUs follow its markers' segments
        table = read_markers(racing)
        across = _forearm_across_epicondyles(table)
        rows += [row("racing", "real markers", seed,
                     _quiet(simulate_from_markers, table, up="y", fs=fs, seed=seed))
                 | {"markers_across_mean": float(np.mean(across)),
                    "markers_across_sd": float(np.std(across))}
                 for seed in range(MISFIT_RACING_SEEDS)]
    return pd.DataFrame(rows)


def miss_parts_table(seeds: int, fs: float = 25.0) -> pd.DataFrame:
    """The realistic profile's flexion and forearm-rotation errors taken apart, on the
    matrix's sessions (seeds 0 to ``seeds`` - 1, every task of :data:`REALISM_TASKS`), for
    armtrack and plain VQF: each session's flexion error as its mean (a constant offset)
    and its S.D. about it, and its rotation error as a proportion of the true rotation
    (the slope, deg per deg, of a line through 0: both are 0 in the start pose) and the
    RMS left about it; deg."""
    rows = []
    realism = _condition_realism("realistic")
    for task in REALISM_TASKS:
        for seed in range(seeds):
            _, session = _matrix_session(task, fs, seed, realism)
            lengths = session.info["measured_lengths_m"]
            flexion = session.truth.elbow_flexion.to_numpy()
            rotation = session.truth.forearm_rotation.to_numpy()
            for method in ("armtrack", "vqf"):
                result = _quiet(track, session.imu, lengths["upper_arm_length"],
                                lengths["forearm_length"], method)
                flexion_error = np.rad2deg(result.elbow_flexion) - flexion
                rotation_error = np.rad2deg(result.forearm_rotation) - rotation
                turned = float(rotation @ rotation)
                slope = float(rotation @ rotation_error) / turned if turned > 0 else 0.0
                rows.append({"task": task, "seed": seed, "method": method,
                             "flexion": _rms(flexion_error),
                             "flexion_offset": float(np.mean(flexion_error)),
                             "flexion_sd": float(np.std(flexion_error)),
                             "rotation": _rms(rotation_error),
                             "rotation_slope": slope,
                             "rotation_left": _rms(rotation_error - slope * rotation),
                             "rotation_mean": float(np.mean(rotation)),
                             "rotation_range": float(np.ptp(rotation))})
    return pd.DataFrame(rows)


def _seed_list(seeds: list) -> str:
    """``seeds 0 and 3``, ``seed 2``, ``no seed``."""
    if not seeds:
        return "no seed"
    names = [str(s) for s in seeds]
    return ("seed " if len(names) == 1 else "seeds ") + (
        names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1])


#: deg: a session whose forearm turns less than this has no rotation slope to report
MISS_PARTS_MIN_RANGE = 10.0


def _miss_parts_report(table: pd.DataFrame, fs: float = 25.0) -> list[str]:
    from armtrack.simulate.realism import SKIN_AXIAL_FOLLOW

    seeds = table.seed.nunique()
    follow = SKIN_AXIAL_FOLLOW["forearm"]
    lines = ["", "## What the realistic flexion and rotation errors are made of", "",
             f"The robustness matrix's realistic sessions (seeds 0-{seeds - 1}, odd seeds left "
             f"arms), {fs:.0f} Hz, against the truth; every figure a root mean square over "
             "the subjects (so that the parts' squares add up to the whole's; the matrix "
             "gives the mean of the sessions' RMS instead). Flexion: each session's RMS "
             "error, its constant part (the session's mean error) and what varies about it "
             "(its S.D.). Forearm rotation: each session's RMS error, the error fitted as a "
             "proportion of the true rotation (a line through 0, where both are in the start "
             "pose): its slope (deg of error per deg of rotation, mean over the subjects; "
             f"where the forearm turns by {MISS_PARTS_MIN_RANGE:.0f} deg or more) and the "
             "RMS left about it; and the true rotation's mean and range over the session "
             "(deg, mean over the subjects). Each cell: armtrack / plain VQF. (This section: "
             "`rb._miss_parts_report(rb.miss_parts_table(10))` of "
             "tests/bench/run_benchmarks.py.)", "",
             "| task | flexion | constant | varying | rotation | slope | left | "
             "true rotation: mean | range |",
             "|---|---|---|---|---|---|---|---|---|"]
    summary = {}
    for task, rows in table.groupby("task", sort=False):
        cells = {}
        for method in ("armtrack", "vqf"):
            r = rows[rows.method == method]
            turned = r.rotation_range >= MISS_PARTS_MIN_RANGE
            cells[method] = {
                "flexion": _rms(r.flexion), "offset": _rms(r.flexion_offset),
                "varying": _rms(r.flexion_sd), "rotation": _rms(r.rotation),
                "left": _rms(r.rotation_left),
                "slope": r.rotation_slope[turned].mean() if turned.all() else np.nan,
                "mean": r.rotation_mean.mean(), "range": r.rotation_range.mean()}
        summary[task] = cells
        a, v = cells["armtrack"], cells["vqf"]
        slope = ("-" if np.isnan(a["slope"])
                 else f"{a['slope']:+.3f} / {v['slope']:+.3f}")
        lines.append(
            f"| {task} | {a['flexion']:.2f} / {v['flexion']:.2f} | {a['offset']:.2f} / "
            f"{v['offset']:.2f} | {a['varying']:.2f} / {v['varying']:.2f} | "
            f"{a['rotation']:.2f} / {v['rotation']:.2f} | {slope} | {a['left']:.2f} / "
            f"{v['left']:.2f} | {a['mean']:+.0f} | {a['range']:.0f} |")
    shares = [summary[t]["armtrack"]["offset"] ** 2 / summary[t]["armtrack"]["flexion"] ** 2
              for t in summary]
    turned_tasks = [t for t in summary if not np.isnan(summary[t]["armtrack"]["slope"])]

    def span(method: str, key: str, digits: str) -> tuple[str, str]:
        values = [summary[t][method][key] for t in turned_tasks]
        return f"{min(values):{digits}}", f"{max(values):{digits}}"

    slopes, left, vqf_left = (span("armtrack", "slope", "+.3f"), span("armtrack", "left", ".2f"),
                              span("vqf", "left", ".2f"))
    by_seed = table[table.task == "rotation"].pivot(index="seed", columns="method",
                                                    values="rotation")
    vqf_below = list(by_seed.index[by_seed.vqf < by_seed.armtrack])
    lines += ["", f"In every task the constant carries {100 * min(shares):.0f}-"
              f"{100 * max(shares):.0f} % of armtrack's flexion error (of its square): a "
              "strap's tilt within the plane the elbow flexes in offsets flexion by a "
              "constant, and neither the elbow's constraint nor, within their standard "
              "errors, the accelerations show it in a session of its own (the sections on "
              "the upper arm's and the forearm's axes above). A shrug, where the elbow "
              "hardly moves, shows nothing of the straps: there armtrack's flexion is "
              f"{summary['shrugging']['armtrack']['flexion']:.2f} deg against VQF's "
              f"{summary['shrugging']['vqf']['flexion']:.2f}. An axes calibration of the "
              "same straps shows the tilts (the section "
              "\"Elbow axes from a calibration recording\"). Where the forearm turns (the "
              "forearm rotation test, circles and rectangles, where it is held turned by "
              f"{summary['circle']['armtrack']['mean']:+.0f} deg on average), armtrack's "
              f"rotation error is mostly a proportion of the rotation, slopes {slopes[0]} to "
              f"{slopes[1]}: the "
              f"forearm's skin turns with {100 * follow:.0f} % of the radius's pronation "
              f"(`soft_tissue`, a slope of {follow - 1:+.2f}), which no sensor on that skin "
              f"can see. What is left about the line is {left[0]}-{left[1]} deg for "
              f"armtrack and {vqf_left[0]}-{vqf_left[1]} for VQF. VQF's "
              "own errors can cancel part of the skin's: in the forearm rotation test its "
              f"rotation is below armtrack's for {_seed_list(vqf_below)}.", ""]
    return lines


def _forearm_across_epicondyles(table) -> np.ndarray:
    """deg (N,): how far a right arm's forearm axis (the epicondyles' midpoint to the
    styloids') leaves the plane perpendicular to the epicondyles' axis, from its markers."""
    def unit(v):
        return v / np.linalg.norm(v, axis=1, keepdims=True)

    from armtrack.simulate.from_markers import landmark_labels

    marker = {key: np.asarray(table.marker(label), float)
              for key, label in landmark_labels("right").items()}
    axis = unit(marker["lateral_epicondyle"] - marker["medial_epicondyle"])
    forearm = unit((marker["radial_styloid"] + marker["ulnar_styloid"]
                    - marker["lateral_epicondyle"] - marker["medial_epicondyle"]) / 2)
    return np.rad2deg(np.arcsin(np.clip(np.sum(axis * forearm, axis=1), -1.0, 1.0)))


def _misfit_report(table: pd.DataFrame, fs: float = 25.0) -> list[str]:
    seeds = table.seed.nunique()
    lines = ["", "## The elbow's constraint as a check of a recording", "",
             f"The matrix's subjects (seeds 0-{seeds - 1}, odd seeds left arms), {fs:.0f} Hz, "
             "tracked by the default: how far the tracked forearm leaves the plane its elbow "
             "flexes in, RMS over the samples with the elbow bent by 20 deg or more (the "
             "tracking notebook's figure, `armtrack.tracking.kinematics."
             "elbow_constraint_misfit`), and how well that ranks the recordings by their "
             "errors against the truth (Spearman's rho over the subjects; positions after one "
             "rigid alignment). (This section: `rb._misfit_report(rb.misfit_table(10))` of "
             "tests/bench/run_benchmarks.py.)", "",
             "| task | profile | misfit (deg): median | range | rho with wrist | "
             "rho with flexion | rho with rotation | frames from the elbow's fits (not the rolls) |",
             "|---|---|---|---|---|---|---|---|"]
    for (task, condition), part in table.groupby(["task", "condition"], sort=False):
        # a rank correlation over fewer sessions says nothing
        rho = {m: (f"{part.misfit.corr(part[m], method='spearman'):+.2f}" if len(part) >= 5
                   else "n/a") for m in ("wrist", "flexion", "rotation")}
        lines.append(f"| {task} | {condition} | {part.misfit.median():.2f} | "
                     f"{part.misfit.min():.2f}-{part.misfit.max():.2f} | "
                     f"{rho['wrist']} | {rho['flexion']} | {rho['rotation']} | "
                     f"{int((part.alignment != 'rolls').sum())} of {len(part)} |")
    real = table[table.condition == "real markers"]
    if len(real):
        lines += ["", f"`racing`: IMUs synthesised from the real wheelchair-racing markers "
                  f"(../shared/data/human-motion, right arm; {len(real)} sessions, each its own "
                  "sensor rolls and noise; no strap tilt or skin of the simulator's): a real "
                  "elbow is no pair of perpendicular hinges (the forearm's axis from the "
                  "styloids leaves the plane across the epicondyles' axis by "
                  f"{real.markers_across_mean.iloc[0]:+.1f} deg on average, S.D. "
                  f"{real.markers_across_sd.iloc[0]:.1f} deg over the capture), so on a real "
                  "arm the figure's level says little of the tracking."]
    realistic = table[table.condition == "realistic"]
    lines += ["", "Realistic, all four tasks together: rho with the wrist's error "
              f"{realistic.misfit.corr(realistic.wrist, method='spearman'):+.2f}, with "
              f"flexion's {realistic.misfit.corr(realistic.flexion, method='spearman'):+.2f}. "
              "The misfit tests the two-hinge model with fixed mountings on a recording "
              "(skin sliding over a turning humerus raises it: circles and rectangles), not "
              "the recording's accuracy: the notebook says so beside the figure."]
    return lines


#: sessions (sensor rolls and noise) synthesised from the real racing markers for the
#: range-of-motion table
RANGE_RACING_SEEDS = 3
#: the range table's methods
RANGE_METHODS = ("armtrack", "vqf")
#: the angles' columns of a truth table, in the order of
#: :data:`armtrack.tracking.range_of_motion.ANGLE_NAMES`
_ANGLE_TRUTH = ("elbow_flexion", "forearm_rotation", "shoulder_plane_of_elevation",
                "shoulder_elevation", "shoulder_axial_rotation")


def range_of_motion_table(seeds: int, fs: float = 25.0) -> pd.DataFrame:
    """Each angle's range of motion over a recording (the tracking notebook's table,
    :func:`armtrack.tracking.range_of_motion.arm_range_of_motion`), tracked by the default
    and by plain VQF, against the same of the truth: the matrix's sessions (seeds 0 to
    ``seeds`` - 1, both profiles, every task) and IMUs synthesised from the real racing
    markers.  One row per session, method and angle, deg."""
    from armtrack.io.markers import read_markers
    from armtrack.simulate.from_markers import simulate_from_markers
    from armtrack.tracking.range_of_motion import arm_range_of_motion

    def rows(task, profile, seed, session):
        truth = np.deg2rad(session.truth[list(_ANGLE_TRUTH)].to_numpy())
        true = arm_range_of_motion(truth[:, 0], truth[:, 1], truth[:, 2:])
        lengths = session.info["measured_lengths_m"]
        out = []
        for method in RANGE_METHODS:
            result = _quiet(track, session.imu, lengths["upper_arm_length"],
                            lengths["forearm_length"], method)
            found = arm_range_of_motion(result.elbow_flexion, result.forearm_rotation,
                                        result.shoulder_angles)
            out += [{"task": task, "profile": profile, "seed": seed, "method": method,
                     "angle": t.angle, "true_range": np.rad2deg(t.extent),
                     "range_error": np.rad2deg(f.extent - t.extent),
                     "minimum_error": np.rad2deg(f.minimum - t.minimum),
                     "maximum_error": np.rad2deg(f.maximum - t.maximum)}
                    for f, t in zip(found, true, strict=True)]
        return out

    table = []
    for profile in ("ideal", "realistic"):
        for task in TASKS:
            for seed in range(seeds):
                table += rows(task, profile, seed,
                              _matrix_session(task, fs, seed, _condition_realism(profile))[1])
    racing = SHARED / "human-motion" / "kinematics_racing_full.c3d"
    if racing.exists():
        markers = read_markers(racing)
        for seed in range(RANGE_RACING_SEEDS):
            table += rows("racing", "real markers", seed,
                          _quiet(simulate_from_markers, markers, up="y", fs=fs, seed=seed))
    return pd.DataFrame(table)


def _range_summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per task, profile, angle and method: the mean true range, and the range's and the
    extremes' errors (RMS over the sessions; the extremes' over both), deg; angles whose
    true range is undefined (the plane of elevation of an arm never raised 20 deg) left
    out."""
    table = table[np.isfinite(table.true_range)]

    def summary(part):
        extremes = np.concatenate([part.minimum_error, part.maximum_error])
        return pd.Series({"true_range": part.true_range.mean(),
                          "range_rms": float(np.sqrt(np.mean(part.range_error ** 2))),
                          "range_mean": part.range_error.mean(),
                          "extremes_rms": float(np.sqrt(np.mean(extremes ** 2)))})

    return table.groupby(["profile", "task", "angle", "method"], sort=False).apply(
        summary, include_groups=False).reset_index()


def _range_report(table: pd.DataFrame, fs: float = 25.0) -> list[str]:
    seeds = table[table.profile == "realistic"].seed.nunique()
    summary = _range_summary(table)
    lines = ["", "## Range of motion", "",
             f"The matrix's subjects (seeds 0-{seeds - 1}, odd seeds left arms), {fs:.0f} Hz, "
             "every task, and IMUs synthesised from the real racing markers "
             f"({RANGE_RACING_SEEDS} sessions): each angle's range of motion over the "
             "recording (the least and greatest value it reaches; the tracking notebook's "
             "table, `armtrack.tracking.range_of_motion`), tracked against the same of the "
             "truth. The ISB plane of elevation and axial rotation only where the arm is "
             "raised 20 deg or more (below it they cannot be told apart), and left out "
             "where it never is; forearm rotation is relative to the start pose, so only its "
             "range is absolute. Each cell: armtrack / plain VQF; `mean` is armtrack's. "
             "(This section: `rb._range_report(rb.range_of_motion_table(10))` of "
             "tests/bench/run_benchmarks.py.)", "",
             "| profile | task | angle | true range (deg) | range error, RMS (deg) | "
             "range error, mean (deg) | extremes' error, RMS (deg) |",
             "|---|---|---|---|---|---|---|"]
    cells = summary.set_index(["profile", "task", "angle", "method"])
    for profile, task, angle in cells.index.droplevel("method").unique():
        ours, vqf = (cells.loc[(profile, task, angle, m)] for m in RANGE_METHODS)
        lines.append(f"| {profile} | {task} | {angle} | {ours.true_range:.1f} | "
                     f"{ours.range_rms:.2f} / {vqf.range_rms:.2f} | {ours.range_mean:+.2f} | "
                     f"{ours.extremes_rms:.2f} / {vqf.extremes_rms:.2f} |")
    real = summary[(summary.profile == "realistic") & (summary.method == "armtrack")]
    flexion = real[real.angle == "elbow flexion"]
    rotation = real[(real.angle == "forearm rotation") & (real.task == "rotation")]
    lines += ["", "Realistic, armtrack, elbow flexion: range error "
              f"{flexion.range_rms.min():.2f}-{flexion.range_rms.max():.2f} deg RMS over the "
              f"tasks, its extremes' {flexion.extremes_rms.min():.2f}-"
              f"{flexion.extremes_rms.max():.2f} deg: a strap tilted within the flexion plane "
              "moves both extremes by one constant and leaves the range as it was. Forearm "
              "rotation in the rotation test: range error "
              f"{rotation.range_mean.iloc[0]:+.2f} deg on a true range of "
              f"{rotation.true_range.iloc[0]:.0f} deg: the skin under the forearm's sensor "
              "follows about 90 % of the radius's pronation (`soft_tissue`, Cutti et al. "
              "2005), and nothing the sensors record tells a smaller turn from a skin that "
              "follows less of it, so forearm rotation's range is the skin's, about a tenth "
              "short of the bones'."]
    return lines


#: the tasks of the per-repetition range table: those that move an elbow angle 10 deg or
#: more in each cycle (:data:`armtrack.validation.ranges.MIN_MOVED_RANGE`; shrugging moves
#: none)
CYCLE_RANGE_TASKS = ("reaching", "rotation", "circle", "rectangle")


def cycle_range_table(seeds: int, fs: float = 25.0) -> pd.DataFrame:
    """Each repetition's range of motion by the IMUs against the optical markers', as
    ``validate`` writes them (``range_of_motion.tsv``,
    :mod:`armtrack.validation.ranges`): the tasks of :data:`CYCLE_RANGE_TASKS`, both
    profiles, seeds 0 to ``seeds`` - 1 (odd seeds left arms), armtrack and plain VQF, with
    the simulated optical markers (their tracing errors) as the reference.  One row per
    session, method, angle and cycle, deg."""
    from armtrack.io.markers import from_recording
    from armtrack.validation.validate import validate

    rows = []
    for profile in ("ideal", "realistic"):
        for task in CYCLE_RANGE_TASKS:
            for seed in range(seeds):
                geometry = random_geometry(np.random.default_rng(1000 + seed))
                session = _quiet(simulate_task, task, geometry, fs=fs, seed=seed,
                                 duration=DURATION.get(task),
                                 realism=_condition_realism(profile),
                                 side=MATRIX_SIDES[seed % 2])
                lengths = session.info["measured_lengths_m"]
                optical = from_recording(session.optical)
                for method in RANGE_METHODS:
                    result = _quiet(track, session.imu, lengths["upper_arm_length"],
                                    lengths["forearm_length"], method)
                    ranges = _quiet(validate, result, optical, test=task).ranges
                    rows += [{"profile": profile, "task": task, "seed": seed,
                              "method": method, "angle": r.angle, "cycle": r.cycle,
                              "optical_range": r.optical_range, "difference": r.difference}
                             for r in ranges.itertuples()]
    return pd.DataFrame(rows)


def _cycle_range_report(table: pd.DataFrame, fs: float = 25.0) -> list[str]:
    seeds = table.seed.nunique()
    table = table[np.isfinite(table.difference)]
    lines = ["", "## Range of motion per repetition, against the optical markers", "",
             f"Seeds 0-{seeds - 1} (odd seeds left arms), {fs:.0f} Hz, each simulated session "
             "validated against its optical markers as `armtrack validate` does (sync, rigid "
             "alignment, joint centres from the markers, the markers' tracing errors): each "
             "repetition's range of motion (`range_of_motion.tsv`, "
             "`armtrack.validation.ranges`: the arc between the angle's extremes in the "
             "cycle, over the samples both systems have), the IMUs' minus the optical "
             "markers'. Only the angles a test moves 10 deg or more per cycle. Pooled over "
             "the subjects' cycles: bias (mean difference), SD and the limits bias +- 1.96 "
             "SD; each cell armtrack / plain VQF. (This section: "
             "`rb._cycle_range_report(rb.cycle_range_table(10))` of "
             "tests/bench/run_benchmarks.py.)", "",
             "| profile | task | angle | cycles | optical range (deg) | bias (deg) | "
             "SD (deg) | limits of agreement (deg) |",
             "|---|---|---|---|---|---|---|---|"]
    groups = table.groupby(["profile", "task", "angle", "method"], sort=False)
    cells = groups.difference.agg(["count", "mean", "std"]).join(
        groups.optical_range.mean())
    for profile, task, angle in cells.index.droplevel("method").unique():
        ours, vqf = (cells.loc[(profile, task, angle, m)] for m in RANGE_METHODS)
        limits = (f"{ours['mean'] - 1.96 * ours['std']:+.2f} to "
                  f"{ours['mean'] + 1.96 * ours['std']:+.2f}")
        lines.append(f"| {profile} | {task} | {angle.replace('_', ' ')} | "
                     f"{int(ours['count'])} | {ours.optical_range:.1f} | "
                     f"{ours['mean']:+.2f} / {vqf['mean']:+.2f} | "
                     f"{ours['std']:.2f} / {vqf['std']:.2f} | {limits} |")
    real = cells.xs(("realistic", "armtrack"), level=("profile", "method"))
    flexion = real.xs("elbow_flexion", level="angle")
    rotation = real.loc[("rotation", "forearm_rotation")]
    vqf_rotation = cells.loc[("realistic", "rotation", "forearm_rotation", "vqf")]
    lines += ["", "Realistic, armtrack: elbow flexion's range per repetition "
              f"{flexion['mean'].min():+.2f} to {flexion['mean'].max():+.2f} deg off the "
              f"optical markers' on average over the tasks (SD {flexion['std'].min():.2f}-"
              f"{flexion['std'].max():.2f} deg); forearm rotation's in the rotation test "
              f"{rotation['mean']:+.2f} deg of {rotation.optical_range:.0f}: the skin under "
              "the sensor follows about 90 % of the radius's pronation (section \"Range of "
              "motion\"), while the markers' wand reads the bones'. Plain VQF "
              f"comes out less short on average ({vqf_rotation['mean']:+.2f} deg) with "
              f"{vqf_rotation['std'] / rotation['std']:.1f} times the spread (SD "
              f"{vqf_rotation['std']:.2f} deg against {rotation['std']:.2f})."]
    return lines


def repetition_table(seeds: int, fs: float = 25.0) -> pd.DataFrame:
    """The repetitions cut on the tracked arm (:meth:`TrackResult.repetitions
    <armtrack.tracking.pipeline.TrackResult.repetitions>`, the IMUs alone) against those cut
    on the truth by the same rule: the matrix's sessions (seeds 0 to ``seeds`` - 1, the
    realistic profile, every task), the default method.  One row per session and angle:
    both counts, the largest shift of a cut (samples, where the counts agree), and each
    repetition's range error against the truth's over the same samples (mean and RMS, deg)."""
    from armtrack.tracking.range_of_motion import ANGLE_NAMES, arm_range_of_motion
    from armtrack.tracking.repetitions import arm_repetitions

    rows = []
    for task in TASKS:
        for seed in range(seeds):
            session = _matrix_session(task, fs, seed, _condition_realism("realistic"))[1]
            truth = session.truth
            lengths = session.info["measured_lengths_m"]
            result = _quiet(track, session.imu, lengths["upper_arm_length"],
                            lengths["forearm_length"])
            true_angles = np.deg2rad(truth[list(_ANGLE_TRUTH)].to_numpy())
            found = result.repetitions()
            true = arm_repetitions(truth.time.to_numpy(),
                                   truth[["wrist_x", "wrist_y", "wrist_z"]].to_numpy(),
                                   true_angles[:, 0], true_angles[:, 1], true_angles[:, 2:], fs)
            same = len(found.items) == len(true.items)
            shift = (max(abs(a.start - b.start) for a, b in zip(found.items, true.items,
                                                                 strict=True))
                     if same and found.items else np.nan)
            for k, angle in enumerate(ANGLE_NAMES):
                errors = []
                for r in found.items:
                    part = slice(r.start, r.stop)
                    reference = arm_range_of_motion(true_angles[part, 0], true_angles[part, 1],
                                                    true_angles[part, 2:])[k].extent
                    errors.append(np.rad2deg(r.ranges[k].extent - reference))
                errors = np.array(errors, dtype=float)
                errors = errors[np.isfinite(errors)]
                rows.append({"task": task, "seed": seed, "angle": angle,
                             "found": len(found.items), "true": len(true.items),
                             "largest_shift": shift, "repetitions": len(errors),
                             "mean_error": errors.mean() if len(errors) else np.nan,
                             "squared_error": float(np.sum(errors ** 2))})
    return pd.DataFrame(rows)


def _repetition_report(table: pd.DataFrame, fs: float = 25.0) -> list[str]:
    seeds = table.seed.nunique()
    sessions = table.drop_duplicates(["task", "seed"])
    lines = ["", "## Range of motion per repetition, from the IMUs alone", "",
             f"The matrix's subjects (seeds 0-{seeds - 1}, odd seeds left arms), realistic "
             f"profile, {fs:.0f} Hz, the default method: the repetitions cut on the tracked "
             "arm (`OUT_repetitions.tsv` of `armtrack track`, `armtrack.tracking.repetitions`) "
             "against those the same rule cuts on the truth, and each repetition's range of "
             "motion against the truth's over the same samples. A session's cuts agree where "
             "both count the same repetitions; `largest shift` is then the farthest a cut "
             "lies from the truth's (samples). (This section: "
             "`rb._repetition_report(rb.repetition_table(10))` of "
             "tests/bench/run_benchmarks.py.)", "",
             "| task | sessions with the truth's count | repetitions per session | "
             "largest shift (samples) | angle | range error, mean (deg) | "
             "range error, RMS (deg) |", "|---|---|---|---|---|---|---|"]
    for task, part in table.groupby("task", sort=False):
        counted = sessions[sessions.task == task]
        agree = int((counted.found == counted.true).sum())
        shift = counted.largest_shift.max()
        for angle, rows in part.groupby("angle", sort=False):
            n = rows.repetitions.sum()
            if not n:
                continue
            mean = float(np.sum(rows.mean_error.fillna(0) * rows.repetitions) / n)
            rms = float(np.sqrt(rows.squared_error.sum() / n))
            lines.append(f"| {task} | {agree} of {len(counted)} | "
                         f"{counted.found.mean():.1f} | "
                         f"{'-' if not np.isfinite(shift) else f'{shift:.0f}'} | {angle} | "
                         f"{mean:+.2f} | {rms:.2f} |")
    flexion = table[table.angle == "elbow flexion"].groupby("task", sort=False).apply(
        lambda rows: np.sqrt(rows.squared_error.sum() / rows.repetitions.sum()),
        include_groups=False)
    lines += ["", f"The tracked arm's repetitions are the truth's in "
              f"{int((sessions.found == sessions.true).sum())} of {len(sessions)} sessions; "
              f"elbow flexion's range per repetition is {flexion.min():.2f}-"
              f"{flexion.max():.2f} deg RMS off the truth's over the tasks."]
    return lines


#: the simulation seed of a visit strapped anew, added to the matrix's seed: the same
#: subject (geometry seed 1000 + seed) and arm, the sensors mounted again (strap tilts and
#: positions drawn anew), a recording of its own
RESTRAP_SEED = 100
#: the re-strap table's methods: no calibration, one of the same straps, one of straps done
#: again since, plain VQF
RESTRAP_METHODS = ("armtrack", "same straps", "straps re-done", "vqf")


def restrap_table(seeds: int, fs: float = 25.0) -> pd.DataFrame:
    """What an axes calibration costs where the straps were done again after it: each task
    of the matrix's subjects (seeds 0 to ``seeds`` - 1, realistic profile) tracked with the
    calibration of the subject's forearm rotation test of the same straps, and with that of
    a rotation test whose sensors were strapped anew (:data:`RESTRAP_SEED`), beside the
    default and plain VQF, against the truth.  What a dataset-wide calibration default
    would do to a visit whose straps were re-done between its tasks."""
    from armtrack.simulate import Realism

    realism = Realism.realistic()
    rows = []
    for seed in range(seeds):
        sessions = {task: _matrix_session(task, fs, seed, realism)[1] for task in REALISM_TASKS}
        restrapped = _matrix_session(AXES_TASK, fs, seed, realism,
                                     simulation_seed=seed + RESTRAP_SEED)[1]
        given = {"armtrack": None, "vqf": None,
                 "same straps": _axes_or_none(sessions[AXES_TASK]),
                 "straps re-done": _axes_or_none(restrapped)}
        for task, session in sessions.items():
            lengths = session.info["measured_lengths_m"]
            for label in RESTRAP_METHODS:
                result = _quiet(track, session.imu, lengths["upper_arm_length"],
                                lengths["forearm_length"],
                                "vqf" if label == "vqf" else "armtrack",
                                axes_calibration=given[label])
                rows.append({"task": task, "seed": seed, "method": label,
                             "calibrated": given[label] is not None,
                             **_scored(result, session.truth)})
    return pd.DataFrame(rows)


def _restrap_report(table: pd.DataFrame) -> list[str]:
    metrics = list(RATIO_METRICS)
    mean = table.groupby(["task", "method"], sort=False)[metrics].mean()
    seeds = table.seed.nunique()
    refused = {label: int((~table[(table.method == label)].drop_duplicates("seed")
                            .calibrated).sum()) for label in RESTRAP_METHODS[1:3]}
    lines = ["", "## An axes calibration after the straps were done again", "",
             f"The robustness matrix's subjects (seeds 0-{seeds - 1}, odd seeds left arms, "
             "realistic profile, 25 Hz): every task tracked with the axes calibration of the "
             f"subject's {AXES_TASK} recording of the same straps (as in the section above), "
             f"and with that of a {AXES_TASK} recording whose sensors were strapped anew "
             f"(simulation seed + {RESTRAP_SEED}: the same subject and arm, new strap tilts "
             "and positions), as a calibration taken for a whole visit or dataset would be "
             "applied where the straps were re-done between its tasks. Calibrations refused: "
             f"{refused['same straps']} and {refused['straps re-done']} of {seeds} (those "
             "tasks tracked without). Against the truth (cm, deg; positions after one rigid "
             "alignment); each cell: armtrack / with the calibration of the same straps / of "
             "straps re-done / plain VQF, and in brackets the two calibrated / VQF. "
             "(This section: `rb._restrap_report(rb.restrap_table(10))` of "
             "tests/bench/run_benchmarks.py.)", "",
             "| task | " + " | ".join(metrics) + " |",
             "|---|" + "---|" * len(metrics)]
    ratios = {label: [] for label in RESTRAP_METHODS[:3]}
    for task in REALISM_TASKS:
        cells = []
        for metric in metrics:
            values = [mean.loc[(task, label), metric] for label in RESTRAP_METHODS]
            for label, value in zip(RESTRAP_METHODS[:3], values[:3], strict=True):
                ratios[label].append((metric, value / values[3]))
            cells.append(" / ".join(_fmt(v) for v in values)
                         + f" ({_fmt(values[1] / values[3])}, {_fmt(values[2] / values[3])})")
        lines.append(f"| {task} | " + " | ".join(cells) + " |")
    summary = []
    for label in RESTRAP_METHODS[:3]:
        pairs = ratios[label]
        above = sum(r > TIE for _, r in pairs)
        means = {m: np.mean([r for k, r in pairs if k == m]) for m in ("wrist", "flexion")}
        summary.append(f"{label}: above 1 in {above} of {len(pairs)} cells, mean ratio to VQF "
                       f"wrist {_fmt(means['wrist'])}, flexion {_fmt(means['flexion'])}")
    lines += ["", "- " + "; ".join(summary) + "."]
    return lines


#: abduction with the humerus's axial rotation, rad per rad, and how far it lags, s (how a
#: subject strays from a pure axial rotation in the humeral rotation test)
COUPLINGS = ((0.0, 0.0), (0.01, 0.0), (0.02, 0.0), (0.05, 0.0), (0.02, 0.25))


def humeral_coupling_table(seeds: int, couplings=COUPLINGS) -> pd.DataFrame:
    """The humeral rotation test done with the upper arm abducting with its axial rotation
    (``couplings``: (rad per rad, lag in s) pairs): how far the upper arm's axis found, and
    the rates' principal direction, lie from the bone's within the flexion plane (what
    shifts flexion), and reaching's flexion tracked with the calibration, against the
    elbow's calibration alone.  Realistic profile, 25 Hz, the matrix's subjects (seeds 0 to
    ``seeds`` - 1), right arms (the truth's axes are then in the sensors' own frames)."""
    from armtrack.simulate import SensorMount

    rows = []
    for seed in range(seeds):
        rotation, reaching = (_right_arm_session(task, seed) for task in (AXES_TASK,
                                                                          "reaching"))
        elbow_only = _axes_or_none(rotation)
        lengths = reaching.info["measured_lengths_m"]
        mount = SensorMount(**rotation.info["geometry"]["upper_arm_sensor"])
        bone, flexion_axis = (mount.segment_from_sensor().T @ np.eye(3)[i] for i in (0, 2))
        for coupling, lag in couplings:
            humeral = _right_arm_session(HUMERAL_TASK, seed, abduction_coupling=coupling,
                                         abduction_lag=lag)
            axis = _quiet(upper_arm_axis_of, humeral.imu, checked=False)
            calibration = _axes_with_upper_arm(elbow_only, humeral, axis)
            found = calibration is not None and calibration.upper_arm_axis is not None
            principal = axis.principal_axis
            row = {"seed": seed, "coupling": coupling, "lag": lag, "refused": not found,
                   "in_plane_error": np.nan,
                   "principal_in_plane": _in_plane_angle(principal, bone, flexion_axis),
                   "sensor_x_in_plane": _in_plane_angle(np.eye(3)[0], bone, flexion_axis)}
            if found:
                row["in_plane_error"] = _in_plane_angle(
                    np.asarray(calibration.upper_arm_axis), bone, flexion_axis)
            for label, given in (("with", calibration), ("without", elbow_only)):
                result = _quiet(track, reaching.imu, lengths["upper_arm_length"],
                                lengths["forearm_length"], axes_calibration=given)
                row[f"flexion_{label}"] = _scored(result, reaching.truth)["flexion"]
            rows.append(row)
    return pd.DataFrame(rows)


def _right_arm_session(task: str, seed: int, **options):
    """The matrix's subject ``seed`` as a right arm, realistic, 25 Hz, no optical markers."""
    from armtrack.simulate import Realism

    geometry = random_geometry(np.random.default_rng(1000 + seed))
    return _quiet(simulate_task, task, geometry, fs=25.0, seed=seed, optical=False,
                  duration=DURATION.get(task), realism=Realism.realistic(), side="right",
                  **options)


def _in_plane_angle(axis: np.ndarray, bone: np.ndarray, flexion_axis: np.ndarray) -> float:
    """deg, signed angle from ``bone`` to ``axis`` about ``flexion_axis``, both made
    perpendicular to it (the part of an axis error that offsets flexion)."""
    a, b = (v - flexion_axis * (v @ flexion_axis) for v in (axis, bone))
    return float(np.rad2deg(np.arctan2(np.cross(b, a) @ flexion_axis, a @ b)))


def _coupling_report(table: pd.DataFrame) -> list[str]:
    seeds = table.seed.nunique()
    lines = ["", "## The humeral rotation test with a coupled abduction", "",
             f"The subject's upper arm abducts with its axial rotation by the given fraction "
             f"(rad per rad: 0.02 is 0.7 deg of abduction with each 35 deg of rotation), "
             f"in phase or lagging by the given time, in the {HUMERAL_TASK} recording the "
             "upper arm's axis is found on (`abduction_coupling`, `abduction_lag` of "
             "`armtrack.simulate.tasks.humeral_rotation`). Realistic profile, 25 Hz, seeds "
             f"0-{seeds - 1} (the matrix's subjects, right arms). In-plane errors: RMS of "
             "the angle to the bone's axis within the flexion plane (what offsets flexion) "
             "of the axis found (`armtrack.tracking.upper_arm_axis`: the swing that goes "
             "with the rotation taken out), of the rates' principal direction (the swing "
             "left in), and of the sensor's x axis (the strap's own tilt); reaching flexion "
             "(RMS, deg, mean over the subjects) tracked with the calibration, and with the "
             "elbow's calibration alone.", "",
             "| coupling | lag (s) | upper-arm part refused | axis found, in-plane error (deg) "
             "| principal direction (deg) | reaching flexion, with (deg) | without (deg) |",
             "|---|---|---|---|---|---|---|",
             f"| (the sensor's x axis) | | | "
             f"{_fmt(np.sqrt(np.mean(table.drop_duplicates('seed').sensor_x_in_plane ** 2)))}"
             " | | | |"]
    for (coupling, lag), part in table.groupby(["coupling", "lag"], sort=False):
        lines.append(f"| {coupling:g} | {lag:g} | {int(part.refused.sum())} of {len(part)} | "
                     f"{_fmt(np.sqrt(np.nanmean(part.in_plane_error ** 2)))} | "
                     f"{_fmt(np.sqrt(np.mean(part.principal_in_plane ** 2)))} | "
                     f"{_fmt(part.flexion_with.mean())} | {_fmt(part.flexion_without.mean())} |")
    return lines


#: the methods of the table without magnetometers: (label, method, 6D, track options)
SIX_D_METHODS = (("armtrack 9D", "armtrack", False, {}),
                 ("armtrack 6D", "armtrack", True, {}),
                 ("hinge correction only", "armtrack", True, {"relative_heading": False}),
                 ("vqf 6D", "vqf", True, {}))


def _without_magnetometers(recording):
    return bids.Recording(recording.sampling_frequency,
                          {n: replace(p, mag=None) for n, p in recording.points.items()},
                          recording.task, metadata=recording.metadata)


def six_d_table(seeds: int, rates=(25.0, 100.0)) -> pd.DataFrame:
    """The robustness matrix's sessions (both profiles, every task) tracked without their
    magnetometers: armtrack's default (the forearm's relative heading from the elbow's
    constraint, :mod:`armtrack.tracking.relative_heading`), the hinge correction alone (the
    default before it) and plain VQF 6D, beside armtrack with the magnetometers; against the
    truth, the lengths a tape measure gives."""
    from armtrack.simulate import Realism

    rows = []
    for fs in rates:
        for profile in ("ideal", "realistic"):
            for task in REALISM_TASKS:
                for seed in range(seeds):
                    _, session = _matrix_session(task, fs, seed, Realism.profile(profile))
                    lengths = session.info["measured_lengths_m"]
                    six_d = _without_magnetometers(session.imu)
                    for label, method, without, options in SIX_D_METHODS:
                        result = _quiet(track, six_d if without else session.imu,
                                        lengths["upper_arm_length"],
                                        lengths["forearm_length"], method, **options)
                        found = result.info.relative_headings
                        rows.append({"fs": fs, "profile": profile, "task": task,
                                     "seed": seed, "method": label,
                                     "found": bool(found and found[0].anchored),
                                     "ambiguous": bool(found and found[0].ambiguous),
                                     **_scored(result, session.truth)})
    return pd.DataFrame(rows)


# --- qmt (Laidig and Seel's toolbox), measured against armtrack's own estimators -------

#: the tasks qmt's estimators are measured on (right arms: the truth's axes are then in the
#: sensors' own frames)
QMT_TASKS = ("reaching", "circle", "rectangle", "rotation")
#: qmt's joint-angle range check as given to it where it may choose between a heading and
#: that heading turned by 180 deg (``useRomConstraints``): intrinsic z-x-y angles of the
#: forearm sensor relative to the upper-arm sensor, rad (flexion turns the forearm sensor
#: about its z axis by -2.7 to 0.2 rad in the sensors' mounting)
QMT_ANGLE_RANGES = np.array([[-2.7, 0.2], [-np.pi, np.pi], [-0.6, 0.6]])
#: the methods of the qmt table: (label, magnetometers, how the heading or axes are found)
QMT_METHODS = (("armtrack", True, None), ("armtrack, Olsson's axes", True, "olsson"),
               ("vqf", True, None), ("armtrack 6D", False, None),
               ("qmt heading, Olsson's axes", False, "olsson"),
               ("qmt heading, true axes", False, "true"),
               ("qmt heading, true axes + range", False, "true+range"), ("vqf 6D", False, None))


def _angle_between_axes(a: np.ndarray, b: np.ndarray) -> float:
    """deg, the angle between two axes whatever their signs."""
    cosine = abs(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.rad2deg(np.arccos(min(1.0, cosine))))


def _olsson_axes(session) -> tuple[np.ndarray, np.ndarray]:
    """qmt's hinge axes (Olsson et al. 2020) of a session: the flexion axis in the upper-arm
    sensor's frame and in the forearm sensor's, unit (3,) each, from acc and gyr alone."""
    import contextlib
    import io

    import qmt

    upper, fore = session.imu.points["upper_arm"], session.imu.points["forearm"]
    with contextlib.redirect_stdout(io.StringIO()):  # it prints its Gauss-Newton steps
        j1, j2 = qmt.jointAxisEstHingeOlsson(upper.acc, fore.acc, upper.gyr, fore.gyr)
    return np.ravel(j1), np.ravel(j2)


def _true_axes(session) -> tuple[np.ndarray, np.ndarray]:
    """The truth's flexion axis in the upper-arm sensor's frame and the forearm's long axis
    in the forearm sensor's (a right arm's session)."""
    from armtrack.simulate import SensorMount

    geometry = session.info["geometry"]
    upper, fore = (SensorMount(**geometry[f"{segment}_sensor"]).segment_from_sensor().T
                   for segment in ("upper_arm", "forearm"))
    return upper @ np.eye(3)[2], fore @ np.eye(3)[0]


def _with_olsson_axes(flexion_axis: np.ndarray, hinge_axis_in_forearm: np.ndarray):
    """A stand-in for :func:`armtrack.tracking.elbow_axes.checked_elbow_axes` that sets the
    segment frames by Olsson's hinge axes, always: the flexion axis as found, the forearm's
    long axis the forearm sensor's x axis made perpendicular to its hinge axis."""
    from armtrack.tracking import elbow_axes

    checked = elbow_axes.checked_elbow_axes

    def olsson(upper, fore, flexion_prior, pronation_prior, fs, **options):
        axes = checked(upper, fore, flexion_prior, pronation_prior, fs, **options)
        x_axis = np.array([1.0, 0.0, 0.0])
        long_axis = x_axis - (x_axis @ hinge_axis_in_forearm) * hinge_axis_in_forearm
        return replace(axes, flexion_axis=flexion_axis * np.sign(flexion_axis @ flexion_prior),
                       pronation_axis=long_axis / np.linalg.norm(long_axis), heading=0.0,
                       skin_twist=0.0, plausible=True, refused="", origin="fitted")
    return olsson


def _with_qmt_heading(session, flexion_axis: np.ndarray, long_axis: np.ndarray,
                      angle_ranges: np.ndarray | None):
    """A stand-in for :func:`armtrack.tracking.pipeline.with_relative_heading` that turns the
    forearm by qmt's ``headingCorrection`` (Laidig et al. 2017, two-degree-of-freedom joint,
    its ``euler`` constraint, qmt's other settings as they come), given the joint's axes in
    the sensors' frames (and ``angle_ranges``, :data:`QMT_ANGLE_RANGES`, where given)."""
    import contextlib
    import io
    from types import SimpleNamespace

    import qmt

    from armtrack.core.rotations import quat_conjugate, quat_multiply

    gyr_upper, gyr_fore = (session.imu.points[p].gyr for p in ("upper_arm", "forearm"))
    settings = {"constraint": "euler"}
    if angle_ranges is not None:
        settings.update(useRomConstraints=True, convention="zxy", angleRanges=angle_ranges)

    def heading(quats, fs, start):
        n = len(quats["upper_arm"])
        with contextlib.redirect_stdout(io.StringIO()):
            turned = qmt.headingCorrection(gyr_upper[:n], gyr_fore[:n], quats["upper_arm"],
                                           quats["forearm"], np.arange(n) / fs,
                                           np.array([flexion_axis, long_axis]), None,
                                           settings)[0]
        turn = quat_multiply(turned, quat_conjugate(quats["forearm"]))
        return ({**quats, "forearm": turned}, SimpleNamespace(anchored=True, ambiguous=False),
                2.0 * np.arctan2(turn[:, 3], turn[:, 0]))
    return heading


def qmt_table(seeds: int) -> pd.DataFrame | None:
    """qmt's estimators in armtrack's place (right arms of the matrix's subjects, realistic
    profile, 25 Hz, :data:`QMT_TASKS`; None without qmt): the flexion axis each finds in the
    upper-arm sensor's frame against the truth's (deg), and the arm tracked with
    :data:`QMT_METHODS` against the truth (the lengths a tape measure gives).

    Olsson's hinge axes (``qmt.jointAxisEstHingeOlsson``) set both segment frames in place of
    armtrack's fitted ones; qmt's heading correction turns the 6D forearm in place of
    :mod:`armtrack.tracking.relative_heading`, given Olsson's flexion axis and the sensor's x
    axis, or the truth's two axes (knowledge no recording gives; with and without qmt's
    range check choosing between the two headings that keep the constraint)."""
    try:
        import qmt  # noqa: F401
    except ImportError:
        return None
    from armtrack.tracking import elbow_axes
    from armtrack.tracking import pipeline as tracking_pipeline

    checked, relative = elbow_axes.checked_elbow_axes, tracking_pipeline.with_relative_heading
    rows = []
    for task in QMT_TASKS:
        for seed in range(seeds):
            session = _right_arm_session(task, seed)
            lengths = session.info["measured_lengths_m"]
            true_flexion, true_long = _true_axes(session)
            olsson_upper, olsson_fore = _olsson_axes(session)
            six_d = _without_magnetometers(session.imu)
            for label, nine_d, how in QMT_METHODS:
                options = {}
                if how == "olsson" and nine_d:
                    elbow_axes.checked_elbow_axes = _with_olsson_axes(olsson_upper, olsson_fore)
                elif how is not None:
                    axes = ((olsson_upper, np.array([1.0, 0.0, 0.0])) if how == "olsson"
                            else (true_flexion, true_long))
                    tracking_pipeline.with_relative_heading = _with_qmt_heading(
                        session, *axes, QMT_ANGLE_RANGES if how == "true+range" else None)
                    options["relative_heading"] = True
                try:
                    result = _quiet(track, session.imu if nine_d else six_d,
                                    lengths["upper_arm_length"], lengths["forearm_length"],
                                    "vqf" if label.startswith("vqf") else "armtrack", **options)
                finally:
                    elbow_axes.checked_elbow_axes = checked
                    tracking_pipeline.with_relative_heading = relative
                row = {"task": task, "seed": seed, "method": label,
                       **_scored(result, session.truth)}
                if label == "armtrack":
                    fitted = result.info.elbow_axes
                    roll = result.info.upper_arm_roll
                    # the assumed axis: sensor z turned by the roll about x (either sign)
                    assumed = min(_angle_between_axes(np.array([0.0, sign * np.sin(roll),
                                                                np.cos(roll)]), true_flexion)
                                  for sign in (1.0, -1.0))
                    found = _angle_between_axes(fitted.flexion_axis, true_flexion)
                    row.update(axis_assumed=assumed, axis_fitted=found,
                               axis_used=found if fitted.plausible else assumed,
                               axis_olsson=_angle_between_axes(olsson_upper, true_flexion),
                               fit_used=fitted.plausible)
                rows.append(row)
    return pd.DataFrame(rows)


def _qmt_report(table: pd.DataFrame | None) -> list[str]:
    """The section of :func:`qmt_table`."""
    lines = ["", "## qmt's estimators in armtrack's place", ""]
    if table is None:
        return lines + ["skipped: qmt not installed (`pip install -e '.[bench]'`)"]
    seeds = table.seed.nunique()
    lines += [f"qmt {_qmt_version()} (Laidig and "
              "Seel's toolbox) holds Olsson et al. 2020's hinge-axis estimation "
              "(`jointAxisEstHingeOlsson`) and Laidig et al. 2017's heading correction for "
              "joints of one to three degrees of freedom (`headingCorrection`): each put in "
              "the place of armtrack's own (`armtrack.tracking.elbow_axes`, "
              "`armtrack.tracking.relative_heading`). The matrix's subjects as right arms "
              f"(seeds 0-{seeds - 1}), realistic profile, 25 Hz; `python -c \"import sys; "
              "sys.path.insert(0, 'tests/bench'); import run_benchmarks as rb; "
              f"print(chr(10).join(rb._qmt_report(rb.qmt_table({seeds}))))\"`.", "",
              "The flexion axis in the upper-arm sensor's frame, angle from the truth's (deg, "
              "RMS over the seeds): `assumed`, the sensor's z axis turned by the roll the "
              "flexion lean gives; `fitted`, armtrack's fit of the elbow's two axes; `used`, "
              "the fit where its checks pass, else the assumed axis (armtrack's default); "
              "`Olsson`, qmt's hinge estimate from acc and gyr.", "",
              "| task | assumed | fitted | used (fits used) | Olsson |", "|---|---|---|---|---|"]
    axes = table[table.method == "armtrack"]
    for task, part in axes.groupby("task", sort=False):
        cells = [_fmt(np.sqrt(np.mean(part[column] ** 2)))
                 for column in ("axis_assumed", "axis_fitted", "axis_used", "axis_olsson")]
        lines.append(f"| {task} | {cells[0]} | {cells[1]} | {cells[2]} "
                     f"({int(part.fit_used.sum())} of {len(part)}) | {cells[3]} |")
    labels = [label for label, *_ in QMT_METHODS]
    metrics = ("wrist", "elbow", "flexion", "rotation")
    means = table.groupby(["task", "method"], sort=False)[list(metrics)].mean()
    lines += ["", "Tracked (mean of the sessions' RMS against the truth, cm and deg; positions "
              "after one rigid alignment). With magnetometers: `armtrack` (default), "
              "`armtrack, Olsson's axes` (both segment frames set by Olsson's hinge axes: the "
              "flexion axis as found, the forearm's long axis the sensor's x axis made "
              "perpendicular to its hinge axis), `vqf`. Without (6D): `armtrack 6D` "
              "(default), qmt's heading correction of the forearm (2-DOF, `euler` "
              "constraint) given Olsson's flexion axis and the sensor's x axis, given the "
              "truth's two axes (what no recording gives), and given them with qmt's angle "
              "range check choosing between the two headings that keep the constraint "
              "(intrinsic z-x-y ranges, `QMT_ANGLE_RANGES`), then `vqf 6D`.", "",
              "| task | method | wrist | elbow | flexion | rotation |",
              "|---|---|---|---|---|---|"]
    for task in table.task.unique():
        for label in labels:
            lines.append(f"| {task} | {label} | " + " | ".join(
                _fmt(means.loc[(task, label), metric]) for metric in metrics) + " |")
    lines += ["", "- " + "; ".join(
        _qmt_tally(means, table.task.unique(), ours, theirs, metrics)
        for ours, theirs in (("armtrack", ("armtrack, Olsson's axes",)),
                             ("armtrack 6D", ("qmt heading, Olsson's axes",)),
                             ("armtrack 6D", ("qmt heading, true axes",
                                              "qmt heading, true axes + range")))) + "."]
    return lines


def _qmt_tally(means: pd.DataFrame, tasks, ours: str, theirs: tuple, metrics) -> str:
    """How many task and metric cells ``ours`` is at or below the best of ``theirs`` in,
    and the cells where it is not."""
    worse = []
    for task in tasks:
        for metric in metrics:
            best = min(means.loc[(task, label), metric] for label in theirs)
            if means.loc[(task, ours), metric] > best:
                worse.append(f"{task} {metric} {_fmt(means.loc[(task, ours), metric])} "
                             f"against {_fmt(best)}")
    cells = len(tasks) * len(metrics)
    return (f"`{ours}` at or below {' or '.join(f'`{label}`' for label in theirs)} in "
            f"{cells - len(worse)} of {cells} cells" +
            (f" (not: {', '.join(worse)})" if worse else ""))


def _qmt_version() -> str:
    from importlib.metadata import version

    return version("qmt")


#: issue 13's targets on the idealised profile (the paper x 2, cm / deg); realistic: paper x 3
ZHOU_TARGETS_IDEAL = {("reaching", "wrist"): 1.4, ("reaching", "elbow"): 2.0,
                      ("reaching", "flexion"): 4.8, ("rotation", "rotation"): 9.7,
                      ("shrugging", "shoulder"): 0.8, ("shrugging", "wrist"): 1.4,
                      ("shrugging", "elbow"): 1.0, ("circle", "wrist"): 3.0,
                      ("rectangle", "wrist"): 3.0}
ZHOU_PAPER = {("reaching", "wrist"): 0.7, ("reaching", "elbow"): 1.0,
              ("reaching", "flexion"): 2.41, ("rotation", "rotation"): 4.83,
              ("shrugging", "shoulder"): 0.4, ("shrugging", "wrist"): 0.7,
              ("shrugging", "elbow"): 0.5, ("circle", "wrist"): 1.5, ("rectangle", "wrist"): 1.2}


def _subject_lambda(session, lengths, reading=None, fs=25.0):
    """λ of a calibration session: vetted as a user's would be; where the vetting refuses it
    (armtrack's smoother sees the shoulder move), the bare regression, counted."""
    try:
        return _quiet(calibrate_lambda, session.imu, *lengths, paper_reading=reading), False
    except ArmtrackError:
        fit = _quiet(lambda_regression, session.imu, *lengths, paper_reading=reading)
        from armtrack.tracking.lambda_calibration import LambdaCalibration
        reading = reading or zhou2008.PaperReading()
        return LambdaCalibration(lam=list(fit.lam), degree=3, residual_rms=list(fit.residual_rms),
                                 source="", subject=None, sampling_frequency=fs,
                                 repetitions=0, upper_arm_length=lengths[0],
                                 forearm_length=lengths[1], gyro_reading=reading.gyro,
                                 integral_reading=reading.integral), True


def zhou2008_table(seeds: int) -> pd.DataFrame:
    """zhou2008 at 25 Hz on both profiles, λ fitted on a separate still-shoulder session of
    the same subject (same profile), with the lengths a tape measure gives: the paper's
    protocol and the estimator everywhere, against the truth."""
    from armtrack.simulate import Realism

    rows = []
    for profile in ("ideal", "realistic"):
        realism = Realism.profile(profile)
        for seed in range(seeds):
            geometry = random_geometry(np.random.default_rng(1000 + seed))
            cal = _quiet(simulate_task, "lambdacal", geometry, fs=25.0, seed=500 + seed,
                         optical=False, realism=realism)
            c = cal.info["measured_lengths_m"]
            lam, refused = _subject_lambda(cal, (c["upper_arm_length"], c["forearm_length"]))
            for task in TASKS:
                session = _quiet(simulate_task, task, geometry, fs=25.0, seed=seed,
                                 optical=False, duration=DURATION.get(task), realism=realism)
                m = session.info["measured_lengths_m"]
                for protocol, mode in (("paper protocol", paper_mode(task)),
                                       ("λ everywhere", "lambda")):
                    result = _quiet(track, session.imu, m["upper_arm_length"],
                                    m["forearm_length"], "zhou2008", shoulder_mode=mode,
                                    lambda_calibration=lam)
                    rows.append({"profile": profile, "task": task, "seed": seed,
                                 "protocol": protocol, "vetting refused λ session": refused,
                                 **_scored(result, session.truth)})
    return pd.DataFrame(rows)


def zhou2008_readings(seeds: int) -> pd.DataFrame:
    """Each reading of the paper alone (the other as chosen), ideal profile, 25 Hz."""
    readings = [zhou2008.PaperReading(gyro=g) for g in zhou2008.GYRO_READINGS]
    readings += [zhou2008.PaperReading(integral=i) for i in zhou2008.INTEGRAL_READINGS[1:]]
    rows = []
    for reading in readings:
        for seed in range(seeds):
            geometry = random_geometry(np.random.default_rng(1000 + seed))
            lengths = (geometry.upper_arm_length, geometry.forearm_length)
            cal = _quiet(simulate_task, "lambdacal", geometry, fs=25.0, seed=500 + seed,
                         optical=False)
            lam, _ = _subject_lambda(cal, lengths, reading)
            row = {"gyro": reading.gyro, "integral": reading.integral, "seed": seed}
            for task, mode in (("reaching", "fixed"), ("circle", "fixed"),
                               ("shrugging", "lambda"), ("reaching", "lambda")):
                session = _quiet(simulate_task, task, geometry, fs=25.0, seed=seed,
                                 optical=False, duration=DURATION.get(task))
                scored = _scored(_quiet(track, session.imu, *lengths, "zhou2008",
                                        shoulder_mode=mode, lambda_calibration=lam,
                                        paper_reading=reading), session.truth)
                if mode == "fixed":
                    row[f"{task} wrist"] = scored["wrist"]
                    row[f"{task} flexion"] = scored["flexion"]
                else:
                    row[f"{task} λ {'shoulder' if task == 'shrugging' else 'wrist'}"] = \
                        scored["shoulder" if task == "shrugging" else "wrist"]
            rows.append(row)
    return pd.DataFrame(rows)


def lambda_transfer(seeds: int) -> pd.DataFrame:
    """λ fitted on one still-shoulder session applied to another of the same subject."""
    from armtrack.simulate import Realism

    rows = []
    for profile in ("ideal", "realistic"):
        realism = Realism.profile(profile)
        for seed in range(seeds):
            geometry = random_geometry(np.random.default_rng(1000 + seed))
            fits, lams = [], []
            for cal_seed in (500 + seed, 600 + seed):
                cal = _quiet(simulate_task, "lambdacal", geometry, fs=25.0, seed=cal_seed,
                             optical=False, realism=realism)
                c = cal.info["measured_lengths_m"]
                lengths = (c["upper_arm_length"], c["forearm_length"])
                fits.append(_quiet(lambda_regression, cal.imu, *lengths))
                lams.append(_subject_lambda(cal, lengths)[0])
            second = fits[1]

            def residual(lam, fit=second):
                return float(np.mean(np.sqrt(np.mean((fit.sa_rate - np.asarray(lam)
                                                      * fit.sb_rate) ** 2, axis=0))))

            session = _quiet(simulate_task, "shrugging", geometry, fs=25.0, seed=seed,
                             optical=False, realism=realism)
            m = session.info["measured_lengths_m"]
            shoulder_cm = [_scored(_quiet(track, session.imu, m["upper_arm_length"],
                                          m["forearm_length"], "zhou2008",
                                          lambda_calibration=lam), session.truth)["shoulder"]
                           for lam in lams]
            rows.append({"profile": profile, "seed": seed,
                         "λ difference": float(np.mean(np.abs(np.subtract(fits[0].lam,
                                                                          fits[1].lam)))),
                         "residual, own λ": residual(second.lam),
                         "residual, λ of the other session": residual(fits[0].lam),
                         "residual, λ = 0": residual(np.zeros(3)),
                         "shrug shoulder, λ of session 1": shoulder_cm[0],
                         "shrug shoulder, λ of session 2": shoulder_cm[1]})
    return pd.DataFrame(rows)


def statistics_calibration(repeats: int = 400) -> dict:
    """False-positive rates at nominal 5 % of the cycle-level test and of the paper's
    per-sample Wilcoxon, on a zero-mean AR(1) error (1-s correlation time, 5 mm) over
    60 s at 25 Hz cut into 3-s cycles; no tracking."""
    from scipy import stats as sps

    from armtrack.validation.agreement import cycle_tests

    fs, seconds, period, tau = 25.0, 60.0, 3.0, 1.0
    n = int(fs * seconds)
    cycles = [slice(int(k * period * fs), int((k + 1) * period * fs))
              for k in range(int(seconds / period))]
    rng = np.random.default_rng(15)
    phi = np.exp(-1.0 / (fs * tau))
    cycle_p, sample_p = [], []
    for _ in range(repeats):
        e = np.empty(n)
        e[0] = rng.normal(scale=0.005)
        shocks = rng.normal(scale=0.005 * np.sqrt(1 - phi**2), size=n)
        for k in range(1, n):
            e[k] = phi * e[k - 1] + shocks[k]
        p_t, _ = cycle_tests(e, cycles)
        cycle_p.append(p_t)
        sample_p.append(sps.wilcoxon(e).pvalue)
    return {"repeats": repeats, "cycle": float(np.mean(np.array(cycle_p) < 0.05)),
            "sample": float(np.mean(np.array(sample_p) < 0.05))}


def rate_timing_table(seeds: int) -> pd.DataFrame:
    """Simulated samples as instants or as period means, read either way, per method."""
    from armtrack.reports.summary import recording_errors

    rows = []
    for sample_timing in ("instant", "interval"):
        for task in ("reaching", "rotation"):
            for seed in range(seeds):
                geometry = random_geometry(np.random.default_rng(seed))
                session = _quiet(simulate_task, task, geometry, fs=25.0, seed=seed,
                                 optical=False, sample_timing=sample_timing)
                for read_as in ("instant", "interval"):
                    for method in ("armtrack", "vqf"):
                        result = _quiet(track, session.imu, geometry.upper_arm_length,
                                        geometry.forearm_length, method, rate_timing=read_as)
                        rows.append({"samples": sample_timing, "task": task, "read as": read_as,
                                     "method": method, **recording_errors(result,
                                                                          session.truth)})
    table = pd.DataFrame(rows)
    keys = ["wrist_rms_cm", "elbow_flexion_rms_deg", "forearm_rotation_rms_deg"]
    return table.groupby(["samples", "task", "read as", "method"], sort=False)[keys].mean() \
        .reset_index()


def increments_table(seeds: int) -> tuple[pd.DataFrame, dict | None]:
    """The sampled rate against the device's own increments (DeltaQ, DeltaV) as what the
    orientation filter is fed: simulated at 25 and 100 Hz with instant or period-mean rows
    (reaching, rotation, circle), and on the real capture 1 the two compared directly."""
    rows = []
    for fs in (25.0, 100.0):
        for timing in ("instant", "interval"):
            for seed in range(seeds):
                geometry = random_geometry(np.random.default_rng(1000 + seed))
                for task in ("reaching", "rotation", "circle"):
                    session = _quiet(simulate_task, task, geometry, fs=fs, seed=seed,
                                     optical=False, duration=DURATION.get(task),
                                     sample_timing=timing, increments=True)
                    for method in ("armtrack", "vqf"):
                        for feed in ("rate", "delta-q", "delta-qv"):
                            result = _quiet(track, session.imu, geometry.upper_arm_length,
                                            geometry.forearm_length, method, increments=feed)
                            rows.append({"fs": fs, "samples": timing, "method": method,
                                         "feed": feed, **_scored(result, session.truth)})
    table = pd.DataFrame(rows).groupby(["fs", "samples", "method", "feed"], sort=False)[
        ["wrist", "flexion", "rotation"]].mean().reset_index()
    capture = None
    path = SHARED / "xbus" / "capture1" / "output.bin"
    if path.exists():
        from armtrack.acquire.devices import XbusStream

        stream = XbusStream()
        samples = [x for x in stream.feed(path.read_bytes(), 0.0) + stream.flush(0.0)
                   if x.delta_q is not None and x.gyr is not None]
        delta_q = np.array([x.delta_q for x in samples])
        rates = np.array([x.gyr for x in samples])
        difference = orientation.rates_from_increments(delta_q, 100.0) - rates
        capture = {"frames": len(samples),
                   "max_difference_deg_s": float(np.rad2deg(np.abs(difference).max())),
                   "rate_rms_deg_s": float(np.rad2deg(np.sqrt(np.mean(rates**2))))}
    return table, capture


#: the replayed sessions: movement with pauses from the first second, and reaching after the
#: still start every recording begins with (the consistency checks learn their floors at
#: the start, and a still start shows them nothing of how the twins differ in movement)
REPLAY_TASKS = ("intermittent", "reaching")


def corruption_replay(minutes: float = 10.0, fs: float = 100.0, seeds=(1, 2, 3),
                      tasks=REPLAY_TASKS) -> pd.DataFrame:
    """Offline replays of two virtual MTi through the measuring stream: 1 % of the bytes
    corrupted and 1 % of the packets dropped, in the layout a recording configures and in
    the captured MTi-G-710's full layout; intact packets lost and corrupted rows taken."""
    rows = []
    for task in tasks:
        session = simulate_task(task, fs=fs, seed=3, optical=False,
                                duration=minutes * 60 + 30)
        rows += [{"session": task, **row}
                 for row in _replayed(session, minutes, fs, seeds)]
    return pd.DataFrame(rows)


def _replayed(session, minutes: float, fs: float, seeds) -> list[dict]:
    from armtrack.acquire.devices import XbusStream
    from armtrack.acquire.virtual import Faults, VirtualMTi

    rows = []
    for layout in ("minimal", "mti-g-710"):
        for seed in seeds:
            for k, point in enumerate(("upper_arm", "forearm")):
                p = session.imu.points[point]
                device = VirtualMTi(p.acc, p.gyr, p.mag, fs, seed=10 * seed + k, layout=layout,
                                    counter_start=65000 * k,
                                    faults=Faults(corrupt=0.01, drop=0.01))
                device._close()
                data = device.stream_bytes(int(minutes * 60 * fs))
                stream, samples = XbusStream(rate=fs), []
                for i in range(0, len(data), 997):
                    samples += stream.feed(data[i:i + 997], 0.0)
                samples += stream.flush(0.0)
                sent = {}
                for e in device.sent:
                    sent.setdefault((e["index"] + device.counter_start) & 0xFFFF, []).append(e)
                taken = {s.counter for s in samples}
                intact = [e for e in device.sent if not (e["dropped"] or e["corrupted"])]
                lost = sum((e["index"] + device.counter_start) & 0xFFFF not in taken
                           for e in intact)

                models = session.info["error_models"][point]
                # the sensor's own white noise per sample (the smallest error that matters)
                noise = {n: models[n]["noise_density"] * np.sqrt(fs / 2)
                         for n in ("acc", "gyr", "mag")}

                def error(s, device=device, sent=sent, noise=noise):
                    """The sample's largest error in units of its sensor's noise (0: sent)."""
                    return min((max(float(np.max(np.abs(np.asarray(getattr(s, n), float)
                                                        - getattr(device, n)[e["index"]]
                                                        .astype(np.float32)))) / noise[n]
                                    for n in ("acc", "gyr", "mag"))
                                for e in sent.get(s.counter, [])), default=np.inf)

                errors = [error(s) for s in samples]
                foreign = sum(e > 0 for e in errors)
                rows.append({"layout": layout, "seed": seed, "device": point,
                             "frames": len(device.sent), "intact": len(intact),
                             "taken": len(samples), "intact lost": lost,
                             "corrupted rows taken": foreign,
                             "beyond the noise": sum(e > 1 for e in errors),
                             "per device-hour": foreign * 60 / minutes})
    return rows


def corruption_section(replay: pd.DataFrame) -> list[str]:
    """The lines of ``## Corrupted bytes, offline replay`` for a :func:`corruption_replay`
    result."""
    keys = ["session", "layout"]
    summary = replay.groupby(keys, sort=False)[["frames", "intact", "taken", "intact lost",
                                                 "corrupted rows taken",
                                                 "beyond the noise"]].sum()
    hours = replay.groupby(keys, sort=False).size() * (replay.frames.iloc[0] / 100.0 / 3600)
    lines = ["## Corrupted bytes, offline replay", "",
             "Two virtual MTi at 100 Hz, 10 minutes, 1 % of the bytes corrupted and 1 % of "
             "the packets dropped, seeds 1-3, through the measuring stream; the layout a "
             "recording configures (counter, fine time, acc, DeltaV, gyr, DeltaQ, mag) "
             "and the captured MTi-G-710's full layout. A corrupted row is one whose "
             "acc, gyr or mag differ from what was sent; `beyond the noise`: by more than "
             "one S.D. of that sensor's white noise per sample. Sessions: "
             "`intermittent`, movement with pauses from the first second; `reaching`, "
             "after the 2-s still start every recording begins with. (This section: "
             "`python -c \"import sys; sys.path.insert(0, 'tests/bench'); import "
             "run_benchmarks as rb; print(chr(10).join(rb.corruption_section("
             "rb.corruption_replay(10.0))))\"`.)", "",
             "| session | layout | frames | intact | taken | intact lost | corrupted rows "
             "taken | per device-hour | beyond the noise | per device-hour |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for (task, layout), r in summary.iterrows():
        lines.append(f"| {task} | {layout} | {r.frames} | {r.intact} | {r.taken} | "
                     f"{r['intact lost']} | {r['corrupted rows taken']} | "
                     f"{r['corrupted rows taken'] / hours[(task, layout)]:.0f} | "
                     f"{r['beyond the noise']} | "
                     f"{r['beyond the noise'] / hours[(task, layout)]:.1f} |")
    lost = int(summary["intact lost"].sum())
    worst = max(summary.loc[key, "corrupted rows taken"] / hours[key] for key in summary.index)
    within = {layout: max((summary.loc[key, "corrupted rows taken"]
                           - summary.loc[key, "beyond the noise"]) / hours[key]
                          for key in summary.index if key[1] == layout)
              for layout in ("minimal", "mti-g-710")}
    lines += ["", f"Targets: 0 intact packets lost ({'met' if lost == 0 else 'missed'}: "
              f"{lost}); at most 1 corrupted row per device-hour "
              f"({'met' if worst <= 1 else 'missed'}: {worst:.0f} at worst).", "",
              "What passes: frames whose checksum the corruption left valid (two or more "
              "bytes altered, 1 in 256 of those) and whose altered bytes all lie where no "
              "check of the values can see them. Most of them differ from what was sent by "
              "less than the sensor's noise (the rows not beyond it: "
              f"{within['minimal']:.0f} per device-hour at most in the layout a recording "
              f"configures, {within['mti-g-710']:.0f} in the full one): the last bytes "
              "of a value, which change it by less than the noise or than two twins may "
              "differ by (a real MTi's Acceleration and DeltaV differ by 2e-4 m/s^2, "
              "capture 1, and the virtual device sends that noise, "
              "`armtrack.acquire.virtual.DELTA_V_SPREAD`; the field is predicted from a "
              "frame before it, so within two samples' noise, about 3 field units on a "
              "field of 50 with 0.35 of noise per sample), or the checksum byte itself. "
              "Such a frame looks like an intact one to any check of its values, so with "
              "1 % of the bytes corrupted and an 8-bit checksum the target cannot be met by "
              "checking values; only fewer corrupted bytes or a stronger checksum would. "
              "The full layout adds items with no twin to be checked by, where the second "
              "altered byte then hides (StatusWord, EulerAngles, the GNSS position and "
              "velocity, which a real device's filter and receiver change by jumps). "
              "Checks between redundant outputs (`armtrack.io.xbus_consistency`): "
              "RateOfTurn against DeltaQ (twins to 1.3e-9 rad/s on the real device, "
              "`PRECISION['rate']` 1e-9 rad/s), Acceleration against DeltaV, the field "
              "against the last one turned by DeltaQ (a field no close frame vouches for "
              "decided by the frame after it, and dropped where that one agrees with the "
              "frame before it instead), and UTCTime against SampleTimeFine "
              "(`clock`: exact on both real captures)."]
    return lines


def real_captures() -> pd.DataFrame | None:
    """The real MTi-G-710 captures through the measuring stream."""
    from armtrack.acquire.devices import XbusStream
    from armtrack.io import xbus

    folder = ROOT.parent / "shared" / "data" / "xbus"
    if not folder.exists():
        return None
    rows = []
    for capture in sorted(p.name for p in folder.iterdir() if p.is_dir()):
        raw = (folder / capture / "output.bin").read_bytes()
        frames = [m for m in xbus.XbusParser().feed(raw) if m.mid == xbus.MID["MTData2"]]
        stream = XbusStream()
        samples = stream.feed(raw, 0.0) + stream.flush(0.0)
        rows.append({"capture": capture, "MTData2 frames": len(frames),
                     "data samples": len(samples),
                     "refused": sum(stream.check.refused.values())})
    return pd.DataFrame(rows)


def _fmt(x, digits=2):
    return f"{x:.{digits}f}"


#: the accuracy targets of the realistic profile (issue: accuracy on real arms)
RATIO_METRICS = ("wrist", "elbow", "flexion", "rotation")
SHOULDER_TARGET = 0.5  # cm
MEAN_RATIO_TARGET = 0.75


#: a ratio counts as worse than VQF above this: where the default gives VQF's result,
#: computed another way (the upper arm turned about its own axis by the skin's lag, which
#: leaves its axis where it was), the two differ by rounding (ratios 1 +- 1e-15)
TIE = 1.0 + 1e-9


def ratio_table(matrix: pd.DataFrame) -> pd.DataFrame:
    """Seed means per (fs, condition, task, method) and armtrack / VQF ratios."""
    metrics = ["wrist", "elbow", "shoulder", "flexion", "rotation"]
    mean = matrix.groupby(["fs", "condition", "task", "method"], sort=False)[metrics].mean()
    ours = mean.xs("armtrack", level="method")
    vqf = mean.xs("vqf", level="method")
    return (ours[list(RATIO_METRICS)] / vqf[list(RATIO_METRICS)]).reset_index()


def _ratio_figure(ratios: pd.DataFrame, path: Path) -> None:
    """Heat map of the armtrack / VQF ratios, one panel per rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rates = sorted(ratios.fs.unique())
    first = ratios[ratios.fs == rates[0]]
    labels = [f"{c} / {t}" if c in ("ideal", "realistic") else c
              for c, t in zip(first.condition, first.task, strict=True)]
    fig, axes = plt.subplots(1, len(rates), figsize=(3.2 + 2.6 * len(rates), 0.3 * len(labels)
                                                     + 1.5), sharey=True, squeeze=False)
    for ax, fs in zip(axes[0], rates, strict=True):
        values = ratios[ratios.fs == fs][list(RATIO_METRICS)].to_numpy()
        image = ax.imshow(np.log2(values), cmap="RdBu_r", vmin=-2, vmax=2, aspect="auto")
        for (i, j), v in np.ndenumerate(values):
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(RATIO_METRICS)), RATIO_METRICS)
        ax.set_title(f"{fs:.0f} Hz")
    axes[0][0].set_yticks(range(len(labels)), labels, fontsize=8)
    fig.colorbar(image, ax=axes[0].tolist(), label="log2(armtrack / VQF): blue better")
    fig.suptitle("armtrack / plain VQF, RMS against the truth")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def _realism_report(matrix: pd.DataFrame, args) -> list[str]:
    metrics = ["wrist", "elbow", "flexion", "rotation", "shoulder"]
    mean = matrix.groupby(["fs", "condition", "task", "method"], sort=False)[metrics].mean()
    ratios = ratio_table(matrix)
    figure = Path(args.out).parent / "figures" / "benchmark_ratios.png"
    _ratio_figure(ratios, figure)
    lines = ["", "## Realistic profile and robustness (issue: accuracy on real arms)", "",
             f"{args.seeds} seeds per cell, {2 * args.seeds} in the realistic rows (the "
             "targets'; a ratio near 1 moves by 0.1-0.2 between sets of 5 seeds) "
             "(random geometry and mounting per seed; odd seeds "
             "are left arms, the mirror images of the right arms those seeds give, tracked as "
             "left arms: they score as their right arms do, to rounding), noise 1, "
             "lengths as participants.tsv would give them; RMS against the simulation truth "
             "(cm, deg; positions after one rigid alignment). `ideal`: the simulator's "
             "idealised profile; `realistic`: every effect of `armtrack.simulate.realism`; the "
             "other rows: reaching (or continuous shrugging) with that effect alone. Each cell: "
             "armtrack / plain VQF / zhou2008 (the paper's protocol: λ from a separate "
             "still-shoulder session where the shoulder moves, held fixed elsewhere), and in "
             "brackets armtrack / VQF (below 1: armtrack better).", "",
             f"![armtrack / VQF ratios]({figure.parent.name}/{figure.name})", "",
             "| fs (Hz) | condition | task | wrist | elbow | flexion | rotation | shoulder |",
             "|---|---|---|---|---|---|---|---|"]
    for (fs, condition, task), _ in mean.groupby(level=[0, 1, 2], sort=False):
        values = {m: mean.loc[(fs, condition, task, m)] for m in ("armtrack", "vqf",
                                                                  "zhou2008")}
        cells = []
        for metric in metrics:
            text = " / ".join(_fmt(values[m][metric]) for m in values)
            if metric != "shoulder":
                text += f" ({_fmt(values['armtrack'][metric] / values['vqf'][metric])})"
            cells.append(text)
        lines.append(f"| {fs:.0f} | {condition} | {task} | " + " | ".join(cells) + " |")
    lines.append("")
    for fs in sorted(ratios.fs.unique()):
        realistic = ratios[(ratios.fs == fs) & (ratios.condition == "realistic")]
        cells = realistic[list(RATIO_METRICS)].to_numpy()
        worse = int(np.sum(cells > TIE))
        shoulder = {label: mean.loc[(fs, condition, task, "armtrack")]["shoulder"]
                    for label, condition, task in (
                        ("realistic continuous shrugs", "realistic", "shrugging"),
                        ("continuous shrugs alone", "continuous_shrugs", "shrugging"),
                        ("realistic reaching (protraction)", "realistic", "reaching"),
                        ("protraction alone", "protraction", "reaching"))}
        wrist, flexion = realistic.wrist.mean(), realistic.flexion.mean()
        first = ratio_table(matrix[(matrix.seed < args.seeds)])
        first = first[(first.fs == fs) & (first.condition == "realistic")]
        first_worse = int(np.sum(first[list(RATIO_METRICS)].to_numpy() > TIE))
        lines.append(
            f"- {fs:.0f} Hz, realistic profile: armtrack/VQF above 1 in {worse} of {cells.size}"
            f" cells (wrist, elbow, flexion, rotation; target 0: "
            f"{'met' if worse == 0 else 'missed'}); mean ratio wrist {wrist:.2f}, flexion "
            f"{flexion:.2f} (target <= {MEAN_RATIO_TARGET}: "
            f"{'met' if max(wrist, flexion) <= MEAN_RATIO_TARGET else 'missed'}); shoulder "
            + ", ".join(f"{k} {v:.2f} cm" for k, v in shoulder.items())
            + f" (target <= {SHOULDER_TARGET}: "
            f"{'met' if max(shoulder.values()) <= SHOULDER_TARGET else 'missed'}). "
            f"Seeds 0-{args.seeds - 1} alone: above 1 in {first_worse} cells, mean ratio "
            f"wrist {first.wrist.mean():.2f}, flexion {first.flexion.mean():.2f}.")
    return lines


def _ablation_report(table: pd.DataFrame, args) -> list[str]:
    metrics = ("wrist", "flexion", "rotation", "shoulder")
    mean = table.groupby(["left_out", "task", "method"], sort=False)[list(metrics)].mean()
    lines = ["", "## What each realistic effect costs: the realistic profile, one effect left out",
             "", f"25 Hz, seeds 0-{args.seeds - 1} (the robustness matrix's subjects and "
             "arms), against the truth (cm, deg; positions after one rigid alignment). Each "
             "cell: armtrack / plain VQF. The first row is the whole realistic profile; each "
             "other row leaves one effect of `armtrack.simulate.realism` out (the cells that "
             "fall most below the first row's are that effect's cost).", "",
             "| left out | " + " | ".join(f"{task} {metric}" for task in ABLATION_TASKS
                                        for metric in metrics) + " |",
             "|---|" + "---|" * (len(ABLATION_TASKS) * len(metrics))]
    for left_out in table.left_out.unique():
        cells = []
        for task in ABLATION_TASKS:
            ours, vqf = (mean.loc[(left_out, task, m)] for m in ("armtrack", "vqf"))
            cells += [f"{_fmt(ours[m])} / {_fmt(vqf[m])}" for m in metrics]
        lines.append(f"| {left_out} | " + " | ".join(cells) + " |")
    return lines


def _six_d_report(table: pd.DataFrame, args) -> list[str]:
    """The section of :func:`six_d_table`."""
    lines = ["", "## Without a magnetometer: the forearm's heading from the elbow", "",
             f"The robustness matrix's sessions (seeds 0-{table.seed.nunique() - 1}, odd "
             "seeds left arms) tracked without their magnetometers (6D): each sensor's orientation "
             "filter keeps a heading of its own, which differ from the start and drift. "
             "`armtrack 6D` (the default) turns the forearm onto the upper arm's heading by "
             "the elbow's two-degree-of-freedom constraint, window by window "
             "(`armtrack.tracking.relative_heading`); `hinge correction only` is the default "
             "before it; `armtrack 9D` is the same sessions with their magnetometers. Lengths "
             "as participants.tsv gives them, against the truth (cm, deg; positions after "
             "one rigid alignment). Each cell: armtrack 9D / armtrack 6D / hinge correction "
             "only / VQF 6D. `found`: sessions whose relative heading was estimated (the "
             "rest keep the hinge correction: the forearm hardly leaves the vertical in "
             "shrugging, and in the forearm rotation test, upper arm hanging still, two "
             "headings keep the constraint exactly); `ambiguous`: of those, the ones "
             "anchored on a window whose heading and its mirror nearly tie (clarity under "
             f"{relative_heading.CLARITY}), taken because the upper arm moves there, with a "
             "warning (before, the hinge correction was kept there too).", "",
             "| fs (Hz) | profile | task | found (ambiguous) | wrist | elbow | flexion | "
             "rotation |",
             "|---|---|---|---|---|---|---|---|"]
    labels = [label for label, *_ in SIX_D_METHODS]
    means = table.groupby(["fs", "profile", "task", "method"], sort=False)[
        ["wrist", "elbow", "flexion", "rotation"]].mean()
    found = table[table.method == "armtrack 6D"].groupby(
        ["fs", "profile", "task"], sort=False).agg(found=("found", "sum"),
                                                   ambiguous=("ambiguous", "sum"),
                                                   count=("found", "count"))
    for (fs, profile, task), counts in found.iterrows():
        cells = [" / ".join(_fmt(means.loc[(fs, profile, task, label), metric])
                            for label in labels)
                 for metric in ("wrist", "elbow", "flexion", "rotation")]
        lines.append(f"| {fs:g} | {profile} | {task} | {counts['found']} of "
                     f"{counts['count']} ({counts['ambiguous']}) | " + " | ".join(cells) + " |")
    return lines



def _axes_report(table: pd.DataFrame, args) -> list[str]:
    metrics = ["wrist", "elbow", "flexion", "rotation", "shoulder"]
    methods = ("armtrack", AXES_METHOD, AXES_UPPER_METHOD, "vqf")
    mean = table.groupby(["fs", "profile", "task", "method"], sort=False)[metrics].mean()
    seeds = table.seed.nunique()
    lines = ["", "## Elbow axes from a calibration recording (the straps left on)", "",
             f"The robustness matrix's subjects (seeds 0-{seeds - 1}, odd seeds left arms), "
             "whose tasks share their straps as in one visit: `armtrack calibrate-axes` on the "
             f"subject's {AXES_TASK} recording (the forearm rotation test: the forearm turns, "
             "which shows its long axis), then every task tracked with `--axes` "
             "(`armtrack.tracking.elbow_axes.calibrated_elbow_axes`: the recording's own fit "
             "with the calibration as its prior where it holds, else the calibration's axes). "
             "Where a calibration is refused, the task is tracked without it, as a user would "
             f"go on. `{AXES_UPPER_METHOD}`: the calibration also given the subject's "
             f"{HUMERAL_TASK} recording (the shoulder's internal/external rotation test, "
             "upper arm at the side, elbow at 90 deg: the humerus turns about its own axis, "
             "which shows the upper arm's long axis, `calibrate-axes --humeral-rotation`, "
             "`armtrack.tracking.upper_arm_axis`); where that part is refused, the elbow's "
             "calibration alone. Noise 1, tape-measured lengths, against the truth (cm, deg; "
             "positions after one rigid alignment). Each cell: armtrack / with the axes "
             "calibration / with the axes and upper-arm calibration / plain VQF, and in "
             "brackets the two calibrated / VQF.", "",
             "| fs (Hz) | profile | task | wrist | elbow | flexion | rotation | shoulder |",
             "|---|---|---|---|---|---|---|---|"]
    for (fs, profile, task), _ in mean.groupby(level=[0, 1, 2], sort=False):
        values = {m: mean.loc[(fs, profile, task, m)] for m in methods}
        cells = []
        for metric in metrics:
            text = " / ".join(_fmt(values[m][metric]) for m in methods)
            text += " (" + ", ".join(_fmt(values[m][metric] / values["vqf"][metric])
                                     for m in methods[1:3]) + ")"
            cells.append(text)
        lines.append(f"| {fs:.0f} | {profile} | {task} | " + " | ".join(cells) + " |")
    lines.append("")
    for (fs, profile), part in table.groupby(["fs", "profile"], sort=False):
        means = part.groupby(["task", "method"])[metrics].mean()
        ratio = {label: (means.xs(label, level=1) / means.xs("vqf", level=1))
                 for label in methods[:3]}
        worse = {label: int(np.sum(ratio[label][list(RATIO_METRICS)].to_numpy() > TIE))
                 for label in methods[1:3]}
        refused = part[~part.calibrated].seed.nunique()
        upper_refused = part[~part.upper_arm_calibrated].seed.nunique()
        used = part[part.method == methods[1]].alignment.value_counts()
        means_of = {label: f"wrist {r.wrist.mean():.2f}, flexion {r.flexion.mean():.2f}, "
                           f"rotation {r.rotation.mean():.2f}" for label, r in ratio.items()}
        per_subject = part.drop_duplicates("seed")
        axis_error = np.sqrt(np.nanmean(per_subject.upper_axis_error ** 2))
        x_error = np.sqrt(np.nanmean(per_subject.sensor_x_error ** 2))
        lines.append(
            f"- {fs:.0f} Hz, {profile}: calibrations refused for {refused} of {seeds} "
            f"subjects, their upper-arm part for {upper_refused}; the upper arm's axis found "
            f"within {axis_error:.2f} deg RMS of the bone's (the sensor's x axis "
            f"{x_error:.2f} deg; the {per_subject.upper_axis_error.notna().sum()} right arms); "
            "mean ratio to VQF with the "
            f"axes calibration {means_of[methods[1]]}, with the axes and upper-arm "
            f"calibration {means_of[methods[2]]} (without: {means_of['armtrack']}); above 1 "
            f"in {worse[methods[1]]} and {worse[methods[2]]} of "
            f"{ratio[methods[1]][list(RATIO_METRICS)].size} cells; segment frames with the "
            "axes calibration: " + ", ".join(f"{k} {v}" for k, v in used.items()) + ".")
    return lines


def _optical_report(optical: pd.DataFrame, args) -> list[str]:
    """The section of the methods scored through ``validate`` against the optical markers."""
    lines = []
    columns = ["wrist", "elbow", "shoulder", "elbow_flexion", "forearm_rotation"]
    mean = optical.groupby(["profile", "task", "method"], sort=False)[columns].mean()
    lines += ["", "## Scored as the paper scored: against the optical markers", "",
              f"`validate` on the simulated optical reference (200 Hz markers with noise "
              f"and soft tissue, their own clock and lab frame): 25 Hz, {args.seeds} seeds "
              "(odd seeds left arms), lengths from participants.tsv; per-axis RMS (cm) averaged over x, y, z and "
              "angle RMS (deg), as in the paper's Tables 2-5. Paper: reaching wrist 0.7, "
              "elbow 1.0, flexion 2.41; shrugging shoulder 0.4, wrist 0.7, elbow 0.5; "
              f"rotation 4.83. `{AXES_METHOD}`: the elbow's axes from the subject's "
              f"{AXES_TASK} recording, the same straps (`armtrack calibrate-axes`, then "
              "`track --axes`; the section \"Elbow axes from a calibration recording\"), "
              "refused for "
              + ", ".join(f"{optical[(optical.profile == p) & optical.refused].seed.nunique()}"
                          f" of {args.seeds} subjects ({p})" for p in ("ideal", "realistic"))
              + f" (there the default); `{AXES_UPPER_METHOD}`: with the upper arm's long "
              f"axis from the subject's {HUMERAL_TASK} recording too (`calibrate-axes "
              "--humeral-rotation`), its upper-arm part refused for "
              + ", ".join(f"{optical[(optical.profile == p) & optical.upper_refused].seed.nunique()}"
                          f" of {args.seeds} subjects ({p})" for p in ("ideal", "realistic"))
              + ".", "",
              "| profile | task | method | wrist | elbow | shoulder | flexion | rotation |",
              "|---|---|---|---|---|---|---|---|"]
    for (profile, task, method), r in mean.iterrows():
        lines.append(f"| {profile} | {task} | {method} | {_fmt(r.wrist)} | "
                     f"{_fmt(r.elbow)} | {_fmt(r.shoulder)} | {_fmt(r.elbow_flexion)} | "
                     f"{_fmt(r.forearm_rotation)} |")
    return lines


def report(acc: pd.DataFrame, broad_table, speed_result, args, drift_table=None,
           load=None, timing=None, replay=None, captures=None, matrix=None,
           optical=None, calibration=None, zhou=None, batch=None, increments=None,
           human=None, long=None, checked=None, ablated=None, axes=None,
           imported=None, raw_imported=None, six_d=None, coupling=None,
           restrap=None, lengths=None, misfits=None, ranges=None,
           cycle_ranges=None, repetitions=None, qmt=None, shoulder_reach=None,
           lever=None, forearm_axis=None, lag_axes=None, miss_parts=None) -> str:
    lines = ["# Benchmarks", "",
             f"Written by `python tests/bench/run_benchmarks.py` ({' '.join(sys.argv[1:])}) on "
             f"{datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC, Python {platform.python_version()}, "
             f"{platform.machine()}, {__import__('os').cpu_count()} cores.", ""]
    lines += ["## Accuracy on simulated tasks", "",
              f"{args.seeds} seeds (each a different random subject geometry and sensor "
              f"mounting) per cell; noise = scale of the MT9B-like sensor errors. Positions: "
              "per-axis RMS averaged over x, y, z after one rigid alignment fitted on wrist "
              "and elbow together (the paper's metric), cm; `3d` = Euclidean RMS. Angles: "
              "RMS, deg; one alignment fitted on wrist, elbow and shoulder together. "
              "Methods: `armtrack` (default; shoulder smoother), `armtrack, fixed shoulder`, "
              "`vqf` (plain VQF + kinematics, fixed shoulder), `zhou2008` (the paper's "
              "pipeline as the paper ran it: λ fitted on a `lambdacal` session of the same "
              "subject and applied in shrugging, the shoulder-originated frame elsewhere), "
              "`zhou2008, λ everywhere` (its estimator on every task), `λ on "
              "armtrack orientation` (the paper's shoulder estimator fed armtrack's "
              "orientations, to separate its two parts). Circle/rectangle sessions are "
              f"{DURATION['circle']:.0f} s here.", ""]
    columns = ["wrist", "wrist_3d", "elbow", "elbow_3d", "shoulder", "flexion", "rotation"]
    mean = acc.groupby(["task", "fs", "noise", "method"])[columns].mean().reset_index()
    lines.append("| task | fs (Hz) | noise | method | wrist | wrist 3d | elbow | elbow 3d | "
                 "shoulder | flexion | rotation |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for _, r in mean.iterrows():
        lines.append(f"| {r.task} | {r.fs:g} | {r.noise:g} | {r.method} | {_fmt(r.wrist)} | "
                     f"{_fmt(r.wrist_3d)} | {_fmt(r.elbow)} | {_fmt(r.elbow_3d)} | "
                     f"{_fmt(r.shoulder)} | {_fmt(r.flexion)} | {_fmt(r.rotation)} |")
    lines += ["", "### Targets (25 Hz, noise 1)", "",
              "| target | paper | armtrack | comparison | met |", "|---|---|---|---|---|"]
    cell = mean[(mean.fs == 25) & (mean.noise == 1)].set_index(["task", "method"])

    def target(label, task, column, limit, paper, other="vqf"):
        ours = cell.loc[(task, "armtrack"), column]
        versus = cell.loc[(task, other), column]
        lines.append(f"| {label} <= {limit} | {paper} | {_fmt(ours)} | {other}: {_fmt(versus)} | "
                     f"{'yes' if ours <= limit else '**no**'} |")

    target("reaching wrist RMS (cm)", "reaching", "wrist", 0.5, 0.7)
    target("reaching elbow RMS (cm)", "reaching", "elbow", 0.3, 1.0)
    target("reaching elbow flexion RMS (deg)", "reaching", "flexion", 1.2, 2.41)
    target("forearm rotation RMS (deg)", "rotation", "rotation", 2.4, 4.83)
    target("shrugging shoulder RMS (cm)", "shrugging", "shoulder", 0.3, 0.4,
           "armtrack, fixed shoulder")
    target("shrugging wrist RMS (cm)", "shrugging", "wrist", 0.5, 0.7, "armtrack, fixed shoulder")
    target("shrugging elbow RMS (cm)", "shrugging", "elbow", 0.4, 0.5, "armtrack, fixed shoulder")
    worse = []
    for (task, fs, noise), group in mean.groupby(["task", "fs", "noise"]):
        g = group.set_index("method")
        for column in ("wrist", "elbow", "flexion", "rotation"):
            if g.loc["armtrack", column] > g.loc["vqf", column] * 1.02 + 1e-3:
                worse.append(f"{task} {fs:g} Hz noise {noise:g} {column}: "
                             f"{_fmt(g.loc['armtrack', column], 3)} vs "
                             f"{_fmt(g.loc['vqf', column], 3)}")
    lines += ["", "No worse than plain VQF on any task (armtrack > 1.02 x VQF + 0.001 listed): "
              + ("none" if not worse else ""), ""]
    lines += [f"- {w}" for w in worse]
    fixed_worse = []
    for (fs, noise), group in mean[mean.task == "reaching"].groupby(["fs", "noise"]):
        g = group.set_index("method")
        for column in ("wrist", "elbow", "shoulder"):
            if g.loc["armtrack", column] > g.loc["armtrack, fixed shoulder", column] + 0.005:
                fixed_worse.append(f"{fs:g} Hz noise {noise:g} {column}: "
                                   f"{_fmt(g.loc['armtrack', column], 3)} vs "
                                   f"{_fmt(g.loc['armtrack, fixed shoulder', column], 3)}")
    lines += ["", "Reaching (shoulder still): estimated shoulder no worse than a fixed one "
              "(listed where worse by > 0.005 cm): " + ("none" if not fixed_worse else ""), ""]
    lines += [f"- {w}" for w in fixed_worse]
    if zhou is not None:
        lines += _zhou_report(zhou, args)
    if drift_table is not None and len(drift_table):
        lines += ["", "## Drift over a 10-minute session (25 Hz, intermittent movement)", "",
                  f"{drift_table.seed.nunique()} sessions of bouts of reaching, shrugging and "
                  "forearm rotation between rests; 3-D error without alignment, cm; slope of a "
                  "line fitted to the error against time, cm/min.", "",
                  "| joint | slope (cm/min) | max error | RMS error per minute 1..10 |",
                  "|---|---|---|---|"]
        for joint, g in drift_table.groupby("joint"):
            per_min = " ".join(_fmt(g[f"min{m}"].mean()) for m in range(1, 11)
                               if f"min{m}" in g)
            lines.append(f"| {joint} | {_fmt(g.slope_cm_per_min.mean(), 3)} (worst "
                         f"{_fmt(g.slope_cm_per_min.abs().max(), 3)}) | "
                         f"{_fmt(g.max_cm.max())} | {per_min} |")
    if broad_table is not None:
        lines += ["", "## Orientation on BROAD (real data, ../shared/data/broad)", "",
                  "RMSE over the movement samples, deg, after removing one constant heading "
                  "offset between the optical and the IMU's world frame (Laidig et al., Data "
                  "2021). Published reference: Madgwick's best single gain averages 4.96 deg "
                  "total over all BROAD trials, VQF 2.9 deg over public sets.", "",
                  "| trial | estimator | total | heading | inclination |", "|---|---|---|---|---|"]
        for _, r in broad_table.iterrows():
            lines.append(f"| {r.trial} | {r.estimator} | {_fmt(r.total)} | {_fmt(r.heading)} "
                         f"| {_fmt(r.inclination)} |")
    else:
        lines += ["", "## Orientation on BROAD", "", "skipped: ../shared/data/broad not found"]
    if load is not None:
        cores = load["cpu_s"] / load["wall_s"]
        lines += ["", "## Recorder load", "",
                  f"Two virtual MTi on pseudo-terminals at 100 Hz with 1 % of the bytes "
                  f"corrupted, {load['minutes']:g} minutes of device time streamed "
                  f"{load['speed']:g}x faster than real time ({_fmt(load['wall_s'], 0)} s wall). "
                  f"Recorder CPU (this process; the devices run in a child): "
                  f"{_fmt(load['cpu_s'], 1)} s, **{_fmt(100 * cores, 1)} % of one core** at "
                  f"{load['speed']:g}x, so about **{_fmt(100 * cores / load['speed'], 1)} %** "
                  f"in real time. Rows written: {load['rows']}; status {load['status']}.", "",
                  "| device | packets kept | intact packets lost | foreign rows | one clock | "
                  "checksum errors | missing rows |", "|---|---|---|---|---|---|---|"]
        for k, point in enumerate(("upper_arm", "forearm")):
            st = load["stats"][point]
            lines.append(f"| {point} | {load['received'][k]} | {load['missing_good'][k]} | "
                         f"{load['foreign'][k]} | {load['one_clock'][k]} | "
                         f"{st['checksum_errors']} | {st['rows_missing']} |")
        lines += ["", "Intact packets lost must be 0; foreign rows are corrupted frames that "
                  "passed the 8-bit Xbus checksum (about 1 in 256 corrupted frames)."]
    if matrix is not None:
        lines += _realism_report(matrix, args)
    if ablated is not None:
        lines += _ablation_report(ablated, args)
    if axes is not None:
        lines += _axes_report(axes, args)
    if coupling is not None:
        lines += _coupling_report(coupling)
    if restrap is not None:
        lines += _restrap_report(restrap)
    if lengths is not None:
        lines += _length_report(lengths)
    if shoulder_reach is not None:
        lines += _shoulder_reach_report(shoulder_reach)
    if lever is not None:
        lines += _lever_report(lever)
    if forearm_axis is not None:
        lines += _forearm_axis_report(forearm_axis)
    if lag_axes is not None:
        lines += _lag_axes_report(lag_axes)
    if misfits is not None:
        lines += _misfit_report(misfits)
    if miss_parts is not None:
        lines += _miss_parts_report(miss_parts)
    if ranges is not None:
        lines += _range_report(ranges)
    if cycle_ranges is not None:
        lines += _cycle_range_report(cycle_ranges)
    if repetitions is not None:
        lines += _repetition_report(repetitions)
    if six_d is not None:
        lines += _six_d_report(six_d, args)
    lines += _qmt_report(qmt)
    if human is not None:
        lines += ["", "## Real human motion: IMUs synthesised from optical markers", "",
                  "`armtrack simulate --from-markers` on the wheelchair-racing capture "
                  "(`../shared/data/human-motion/kinematics_racing_full.c3d`, right arm, 10 s "
                  "at 70 Hz, elbow 8-107 deg, rates to 1000 deg/s): the segments, joint "
                  "centres and angles from the markers are the truth; a 2.5-s start pose and a "
                  "2-s move into the first recorded pose precede the movement (the protocol a "
                  "recording follows); MT9B errors with +-16 g / +-2000 deg/s ranges; "
                  f"{args.seeds} seeds (sensor rolls and noise). Shoulder fixed in every "
                  "method (the trunk moves in this task: the shoulder travels 20 cm, which no "
                  "arm-only tracker follows, hence the 5-cm positions). The left arm is the "
                  "markers mirrored in a vertical plane (the capture has the right arm's "
                  "landmarks only), its segments built from its own markers and tracked as a "
                  "left arm; its forearm rotation has the right arm's sign. RMS (cm, deg).", "",
                  "| arm | fs (Hz) | method | wrist | elbow | shoulder | flexion | rotation |",
                  "|---|---|---|---|---|---|---|---|"]
        for _, r in human.iterrows():
            lines.append(f"| {r.arm} | {r.fs:g} | {r.method} | {_fmt(r.wrist)} | "
                         f"{_fmt(r.elbow)} | {_fmt(r.shoulder)} | {_fmt(r.flexion)} | "
                         f"{_fmt(r.rotation)} |")
        lines += ["", "The hinge correction, which changes nothing measurable on the simulator "
                  "(a perfect hinge), makes a real elbow's flexion and rotation worse with a "
                  "magnetometer: it runs only without one, and there only where the forearm's "
                  "relative heading is not found. Without a magnetometer (6D) the two "
                  "sensors' headings differ from the start: `armtrack 6D` brings the "
                  "forearm's onto the upper arm's by the elbow's constraint, window by window "
                  "(`armtrack.tracking.relative_heading`, the section \"Without a "
                  "magnetometer\" above); `hinge correction only` is the default before it."]
    if calibration is not None:
        c = calibration
        lines += ["", "## Validation statistics: false positives on autocorrelated errors", "",
                  f"{c['repeats']} repeats of a zero-mean AR(1) error (1-s correlation time, "
                  "5 mm) over 60 s at 25 Hz, 3-s cycles, nominal 5 %: the cycle-level test of "
                  "`agreement.tsv` (`p_t_cycles`, target 3-8 %) rejects in "
                  f"**{100 * c['cycle']:.1f} %**; the paper's per-sample Wilcoxon in "
                  f"**{100 * c['sample']:.1f} %**."]
    if optical is not None:
        lines += _optical_report(optical, args)
    if timing is not None:
        lines += ["", "## Rate timing: instants or period means", "",
                  f"Simulated 25 Hz sessions ({args.seeds} seeds, noise 1) whose IMU rows are the "
                  "ideal signal at their instant (the simulator's default) or its mean over the "
                  "sample period ending there (what real sensors' decimation filters report), "
                  "each read both ways; RMS against the simulation truth. `armtrack` feeds "
                  "instants at mid-step and intervals as they are; plain `vqf` always feeds them "
                  "as they are.", "",
                  "| samples | task | read as | method | wrist (cm) | flexion (deg) | rotation (deg) |",
                  "|---|---|---|---|---|---|---|"]
        for _, r in timing.iterrows():
            lines.append(f"| {r['samples']} | {r.task} | {r['read as']} | {r.method} | "
                         f"{_fmt(r.wrist_rms_cm)} | {_fmt(r.elbow_flexion_rms_deg)} | "
                         f"{_fmt(r.forearm_rotation_rms_deg)} |")
        lines += ["", "Read the way they were sampled, period-mean samples give armtrack and plain "
                  "VQF nearly the same accuracy: much of armtrack's lead over plain VQF in the "
                  "accuracy table above comes from the idealised (instant) sampling, not from "
                  "the tracker. `track` reads a recording's `SampleTiming` sidecar field "
                  "(the simulator writes `instant`) and assumes `interval` without it."]
    if increments is not None:
        table, capture = increments
        lines += ["", "## Device increments: DeltaQ / DeltaV or the sampled rate", "",
                  f"Simulated sessions with the device's own increments ({args.seeds} seeds; "
                  "reaching, rotation, circle; noise 1; the increments carry the same sensor "
                  "errors as the row's rate, only their timing differs), rows sampled at "
                  "their instant or as period means; what orientation estimation is fed: "
                  "`rate` (the sampled rate of turn, armtrack at mid-step for instants), "
                  "`delta-q` (the rate that turns the sensor by DeltaQ over the period), "
                  "`delta-qv` (and DeltaV x fs for the specific force). RMS against the "
                  "truth (cm, deg).", "",
                  "| fs (Hz) | samples | method | feed | wrist | flexion | rotation |",
                  "|---|---|---|---|---|---|---|"]
        for _, r in table.iterrows():
            lines.append(f"| {r.fs:g} | {r.samples} | {r.method} | {r.feed} | "
                         f"{_fmt(r.wrist, 3)} | {_fmt(r.flexion, 3)} | {_fmt(r.rotation, 3)} |")
        if capture is not None:
            lines += ["", f"Real capture 1 (MTi-G-710, 100 Hz, {capture['frames']} frames "
                      "carrying both): the rate of each DeltaQ over its period differs from "
                      "the frame's RateOfTurn by at most "
                      f"{capture['max_difference_deg_s']:.1e} deg/s (the rate itself "
                      f"{capture['rate_rms_deg_s']:.2f} deg/s RMS): this device reports its "
                      "rate of turn as the period's mean, and on it the two feeds coincide."]
        lines += ["", "`delta-q` is never worse than the sampled rate and is much better "
                  "for a filter fed instants as they are; `delta-qv` gains nothing. "
                  "Default: `delta-q` where a recording carries DeltaQ (a recording from "
                  "Xsens devices configures it; `--increments rate` declines)."]
    if captures is not None:
        lines += ["", "## Real Xsens captures (../shared/data/xbus)", "",
                  "| capture | MTData2 frames | data samples | refused |", "|---|---|---|---|"]
        for _, r in captures.iterrows():
            lines.append(f"| {r.capture} | {r['MTData2 frames']} | {r['data samples']} | "
                         f"{r.refused} |")
        lines += ["", "Frames without a sampled quantity are the GNSS receiver's event packets "
                  "(PVT and satellite records): taken, but no sample."]
    if replay is not None:
        lines += ["", *corruption_section(replay)]
    if batch is not None:
        lines += ["", *dask_section(batch)]
    if long is not None:
        lines += ["", *long_tracking_section(long)]
    if imported:
        lines += ["", "## Importing long MT Manager exports", "",
                  "`armtrack import mtmanager` of two 100 Hz exports (PacketCounter, "
                  "SampleTimeFine, Acc, Gyr, Mag, Quat; a 1-minute reaching session laid end "
                  "to end): wall time and peak resident memory of the whole command. The "
                  "exports are read "
                  "`armtrack.io.importers.READ_ROWS` rows at a time, twice (once for each "
                  "column's decimals, once to write the rows: the same files as a whole-file "
                  "import, tests/io/test_importers.py).", "",
                  "| exports | files (MB) | time (s) | peak memory (MB) |", "|---|---|---|---|"]
        lines += [f"| {row['hours']:g} h | {row['file_mb']:.0f} | {_fmt(row['time_s'], 1)} | "
                  f"{row['peak_mb']:.0f} |" for row in imported]
        first, last = imported[0], imported[-1]
        growth = (last["peak_mb"] - first["peak_mb"]) / (last["hours"] - first["hours"])
        lines += ["", f"Memory grows by {growth:.0f} MB per further hour of export here. Before "
                  "(the exports read whole): 348 MB on 15 minutes, 762 MB on 1 hour "
                  "(2026-12-15, the same exports)."]
    if raw_imported:
        lines += ["", "## Importing raw Xbus logs", "",
                  "`armtrack import xbus` of two raw logs of virtual MTi at 100 Hz in the "
                  "captured MTi-G-710's layout (a reaching session's signals): wall time and "
                  "peak resident memory of the whole command. Every frame goes through the "
                  "measuring stream's checks, as in live acquisition "
                  "(`armtrack.acquire.devices.XbusStream`); a first look decodes only each "
                  "log's head and tail (`armtrack.acquire.replay.scan_log`).", "",
                  "| logs | files (MB) | frames | time (s) | per frame (ms) | peak memory (MB) |",
                  "|---|---|---|---|---|---|"]
        lines += [f"| 2 x {row['minutes']:g} min | {row['file_mb']:.0f} | {row['frames']} | "
                  f"{_fmt(row['time_s'], 1)} | {1e3 * row['time_s'] / row['frames']:.3f} | "
                  f"{row['peak_mb']:.0f} |" for row in raw_imported]
        lines += ["", "Before (2026-12-18, in-process, 2 x 4-minute logs of this layout): "
                  "36.1 s, 0.75 ms a frame, each log decoded twice with the checks' small "
                  "numpy arrays; then 26.7 s decoding each once, 13.0 s with the per-frame "
                  "checks on Python floats."]
    if checked is not None:
        c = checked
        # how peak memory grows in windows, over the longest run
        longest = (c["day_sessions"] / c["sessions"] if "day_s" in c else 4.0,
                   c["day_peak_mb"] if "day_s" in c else c["four_windows_peak_mb"])
        growth = (longest[1] - c["windows_peak_mb"]) / (longest[0] - 1)
        lines += ["", "## Validating a long optical recording", "",
                  f"`armtrack validate --no-figures` of {c['minutes']:.0f} minutes of optical "
                  f"markers at {c['rate']:.0f} Hz against a 100 Hz track table (a 10-minute "
                  f"reaching session laid end to end {c['sessions']} times; lag "
                  f"{c['lag_s']:+.3f} s, correlation {c['correlation']:.2f}); peak resident "
                  "memory and wall time of the whole command. The reader keeps only the "
                  "markers the joint centres use (`armtrack.validation.joint_centres."
                  "marker_labels`), so a lab's whole-body set costs parsing time, not memory.",
                  "", "| markers in the file | file (MB) | time (s) | peak memory (MB) |",
                  "|---|---|---|---|",
                  f"| the simulator's {c['markers']} | {c['set_file_mb']:.0f} | "
                  f"{_fmt(c['set_s'], 1)} | {c['set_peak_mb']:.0f} |",
                  f"| those and {c['extra_markers']} more | {c['whole_body_file_mb']:.0f} | "
                  f"{_fmt(c['whole_body_s'], 1)} | {c['whole_body_peak_mb']:.0f} |",
                  f"| the simulator's {c['markers']}, twice as long ({2 * c['minutes']:.0f} "
                  f"minutes; by default in windows, beyond 75 minutes) | "
                  f"{c['twice_file_mb']:.0f} | {_fmt(c['twice_s'], 1)} | "
                  f"{c['twice_peak_mb']:.0f} |",
                  f"| the simulator's {c['markers']}, in windows (`--window 300`) | "
                  f"{c['windows_file_mb']:.0f} | {_fmt(c['windows_s'], 1)} | "
                  f"{c['windows_peak_mb']:.0f} |",
                  f"| the simulator's {c['markers']}, {2 * c['minutes']:.0f} minutes in "
                  f"windows | {c['twice_windows_file_mb']:.0f} | "
                  f"{_fmt(c['twice_windows_s'], 1)} | {c['twice_windows_peak_mb']:.0f} |",
                  f"| the simulator's {c['markers']}, {4 * c['minutes']:.0f} minutes in "
                  f"windows | {c['four_windows_file_mb']:.0f} | "
                  f"{_fmt(c['four_windows_s'], 1)} | {c['four_windows_peak_mb']:.0f} |",
                  *([f"| the simulator's {c['markers']}, "
                     f"{c['day_sessions'] * c['minutes'] / c['sessions'] / 60:.0f} hours (by "
                     f"default in windows) | {c['day_file_mb']:.0f} | {_fmt(c['day_s'], 0)} | "
                     f"{c['day_peak_mb']:.0f} |"] if 'day_s' in c else []),
                  *([f"| the simulator's {c['markers']} as a C3D, whole (`--window 0`) | "
                     f"{c['c3d']['file_mb']:.0f} | {_fmt(c['c3d']['whole_s'], 1)} | "
                     f"{c['c3d']['whole_peak_mb']:.0f} |",
                     f"| the simulator's {c['markers']} as a C3D, in windows (`--window 300`) | "
                     f"{c['c3d']['file_mb']:.0f} | {_fmt(c['c3d']['windows_s'], 1)} | "
                     f"{c['c3d']['windows_peak_mb']:.0f} |"] if 'c3d' in c else []), "",
                  *([f"The C3D (Intel floats, mm) is read a block of frames at a time "
                     "(`armtrack.io.markers.iter_c3d`: the `c3d` package for the header and "
                     "parameters, numpy for the data); a process that only reads it with ezc3d "
                     f"peaks at {c['c3d']['ezc3d_peak_mb']:.0f} MB. C3D in windows against "
                     f"whole: largest difference {c['c3d']['windows_difference']:.1e}.", ""]
                    if 'c3d' in c else []),
                  f"Tables identical with and without the extra markers: "
                  f"{'yes' if c['identical'] else '**no**'}. In windows against whole: largest "
                  f"difference {c['windows_difference']:.1e} in any number of the tables as "
                  "written (m, deg, statistics); the tests find them within 1e-9 absolute or 1e-7 relative before "
                  "writing, on recordings with occlusions across the windows' ends "
                  "(tests/validation/test_long_validation.py). Whole, the memory grows with "
                  "the recording (the markers, the joint centres at the optical rate and the "
                  "compared series are kept whole). In windows "
                  "(`armtrack.validation.long_validation`) the track table and the markers "
                  "go to temporary files a block at a time, the joint-centre model, the "
                  "transform, the cycles' directions, the lag's cross-correlations and the "
                  "means, spreads and correlations come from sums "
                  "(`armtrack.validation.streamed_stats`), the reference is resampled window "
                  "by window; what is still held whole is a few series of one value per "
                  "sample: one compared series' differences (Wilcoxon's ranks, counted from "
                  "its sorted positive and negative halves), the signal that cuts the cycles, "
                  "the rows' validity. Memory grows by "
                  f"{growth:.0f} MB per further {c['minutes']:.0f} minutes here at 100 Hz "
                  f"(from {c['minutes']:.0f} minutes to the longest run). No target in the "
                  "issue. The lag search is one FFT cross-correlation per sum, a block at a "
                  "time (`armtrack.validation.sync.lag_correlations`), and the cycles' "
                  "statistics are computed together for the cycles of one length "
                  "(`armtrack.validation.stats.cycle_agreement`), both equal to the loops "
                  "they replace to rounding (tests/validation); before them the same hour "
                  "took 24-27 s and 590-633 MB."]
    if speed_result:
        lines += ["", *speed_section(speed_result)]
    return "\n".join(lines) + "\n"


def long_tracking_section(long: dict) -> list[str]:
    """The lines of ``## Day-long recordings in bounded memory`` for a
    :func:`long_tracking` result."""
    day_target = long["day_ratio"] <= 1.2
    together = long["day_together_mb"]
    # sampled every 0.2 s, it can miss a peak: never less than the largest process's
    day_memory = max(together, long["day_peak_mb"]) if np.isfinite(together) \
        else long["day_peak_mb"]
    memory_target = day_memory <= 1000
    return ["## Day-long recordings in bounded memory", "",
            f"`armtrack track` (default options) on 1 h and on {long['hours']} h at "
            "100 Hz, two 9-D sensors (1-minute reaching sessions laid end to end); peak "
            "resident memory of the largest process, and of the command and its "
            "orientation worker together (`armtrack.tracking.orientation_worker`, "
            "sampled every 0.2 s); wall time of the whole command (the 1-hour "
            "time the median of 3 runs before the day runs and 3 after them; the day "
            "the mean of two runs, "
            f"{' and '.join(_fmt(x, 1) for x in long['day_runs_s'])} s). Beyond 75 "
            "minutes a recording is tracked in "
            "windows (`armtrack.tracking.long_recordings`); up to that, whole, as "
            "before, unless `--window` asks for windows.", "",
            "| recording | rows | time (s) | peak memory (MB) | with its worker (MB) "
            "| target |",
            "|---|---|---|---|---|---|",
            f"| 1 h (default: whole, as before) | {long['day_rows'] // long['hours']}"
            f" | {_fmt(long['hour_s'])} | {long['hour_peak_mb']:.0f} | "
            f"{long['hour_together_mb']:.0f} | unchanged |",
            f"| 1 h in windows (`--window 300`) | {long['day_rows'] // long['hours']} | "
            f"{_fmt(long['hour_windows_s'])} | {long['hour_windows_peak_mb']:.0f} | | "
            f"{_fmt(long['hour_windows_s'] / long['hour_s'])} x the time |",
            f"| {long['hours']} h | {long['day_rows']} | {_fmt(long['day_s'], 1)} | "
            f"{long['day_peak_mb']:.0f} | {together:.0f} | <= 1000 MB "
            f"({'met' if memory_target else '**missed**'}); <= 1.2 x {long['hours']} x "
            f"the 1-hour time: {_fmt(long['day_ratio'])} "
            f"({'met' if day_target else '**missed**'}) |", "",
            f"Windows against whole-recording tracking (`--window 0`) on 2 h: largest "
            f"difference {long['two_hour_position_diff_mm']:.3f} mm in the positions "
            f"and {long['two_hour_angle_diff_deg']:.4f} deg in the angles, as written "
            "(1 um and 1e-4 deg); the tests find under 1e-9 of either before writing."]


def speed_section(s: dict) -> list[str]:
    """The lines of ``## Speed`` for a :func:`speed` result."""
    return ["## Speed", "",
            f"`armtrack track` on a 1-hour, 100 Hz two-sensor recording ({s['samples']} "
            f"samples per sensor), whole command (start-up, read, track, write; the "
            f"forearm's VQF in a second process started with the command, "
            f"`armtrack.tracking.orientation_worker`), median "
            f"of {s['repeats']}: **{_fmt(s['track_s'])} s**; baseline, a Python process "
            f"that reads the same file with `armtrack.io.bids.read_motion` and runs "
            f"`vqf.offlineVQF` on both sensors: **{_fmt(s['baseline_s'])} s**. Ratio "
            f"**{_fmt(s['ratio'])}** (target <= 1.5; single runs "
            f"{_fmt(s['ratio_range'][0])} to {_fmt(s['ratio_range'][1])}: this virtual "
            f"machine's speed varies); {s['samples_per_s'] / 1e6:.2f} M sensor-samples/s "
            f"end to end. With `--shoulder fixed` (no shoulder smoother, which also "
            f"imports scipy.linalg): **{_fmt(s['fixed_s'])} s**, ratio "
            f"**{_fmt(s['fixed_ratio'])}**. With `--repetitions on` (the default cuts a "
            "recording into repetitions only up to 30 min, `armtrack.tracking.repetitions`; "
            "an hour's cut costs the import of scipy.signal's peak finder, which imports "
            f"scipy.stats): **{_fmt(s['repetitions_s'])} s**, ratio "
            f"**{_fmt(s['repetitions_ratio'])}**. The command asks for ordinary pages for its "
            "arrays (`armtrack.core.memory.prefer_small_pages`: where the kernel compacts "
            "memory for transparent huge pages on demand, fresh arrays stall) and has "
            "glibc reuse freed ones (`armtrack.core.memory.reuse_freed_memory`), has "
            "BLAS compute in the calling thread (`armtrack.core.blas_threads`) and keeps "
            "its imports out of the garbage collector's passes "
            "(`armtrack.core.garbage`); the baseline given the same "
            "(`NUMPY_MADVISE_HUGEPAGE=0`, `MALLOC_MMAP_THRESHOLD_` and "
            "`MALLOC_TRIM_THRESHOLD_`, `OPENBLAS_NUM_THREADS=1`, `gc.freeze()` after "
            "its imports): "
            f"**{_fmt(s['small_pages_baseline_s'])} s**, ratio "
            f"**{_fmt(s['small_pages_ratio'])}** (target <= 1.5: "
            f"{'met' if s['small_pages_ratio'] <= 1.5 else '**missed**'})."]


def _zhou_report(zhou: dict, args) -> list[str]:
    table, readings, transfer = zhou["table"], zhou["readings"], zhou["transfer"]
    columns = ["wrist", "elbow", "shoulder", "flexion", "rotation"]
    mean = table.groupby(["profile", "protocol", "task"], sort=False)[columns].mean()
    refused = int(table.groupby(["profile", "seed"])["vetting refused λ session"].first().sum())
    lines = ["", "## zhou2008: the paper's pipeline against its own numbers", "",
             f"25 Hz, {args.seeds} seeds (random geometry per seed), λ fitted on a separate "
             "`lambdacal` session of the same subject and profile, lengths as participants.tsv "
             "gives them, scored against the simulation truth as the accuracy table is (cm, "
             "deg). *paper protocol*: the λ estimator in the shrugging test, the "
             "shoulder-originated frame (fixed shoulder) in the others, as the paper ran "
             "them; *λ everywhere*: the estimator on every task. Targets (issue 13): ideal "
             "within 2 x the paper, realistic within 3 x. "
             f"λ sessions refused by the vetting (bare regression used): {refused}.", "",
             "| profile | protocol | target | paper | measured | limit | met |",
             "|---|---|---|---|---|---|---|"]
    misses = []
    for profile in ("ideal", "realistic"):
        for protocol in ("paper protocol", "λ everywhere"):
            for (task, column), paper in ZHOU_PAPER.items():
                limit = (ZHOU_TARGETS_IDEAL[(task, column)] if profile == "ideal"
                         else round(3 * paper, 2))
                value = mean.loc[(profile, protocol, task), column]
                met = bool(np.isfinite(value) and value <= limit)
                if not met:
                    misses.append(f"{profile}, {protocol}: {task} {column} {_fmt(value)} > "
                                  f"{limit:g}")
                lines.append(f"| {profile} | {protocol} | {task} {column} | {paper:g} | "
                             f"{_fmt(value)} | {limit:g} | {'yes' if met else '**no**'} |")
    finite = bool(np.isfinite(table[columns].to_numpy()).all())
    lines += ["", f"Finite everywhere: {'yes' if finite else '**no**'}. Missed: "
              + ("none" if not misses else "; ".join(misses)) + "."]
    cols = [c for c in readings.columns if c not in ("gyro", "integral", "seed")]
    by = readings.groupby(["gyro", "integral"], sort=False)[cols].mean()
    lines += ["", "### Readings of the paper, each alone", "",
              f"Idealised profile, 25 Hz, {args.seeds} seeds, λ refitted with each reading; "
              "reaching and circle with the shoulder fixed, shrugging and `reaching λ` with "
              "the estimator (cm, deg). Chosen: gyroscope `rest-offset`, integrals "
              "`still-windows-highpass` (armtrack/tracking/zhou2008.py explains each).", "",
              "| gyroscope | integrals | " + " | ".join(cols) + " |",
              "|---|---|" + "---|" * len(cols)]
    for (gyro, integral), r in by.iterrows():
        lines.append(f"| {gyro} | {integral} | " + " | ".join(_fmt(r[c]) for c in cols) + " |")
    t = transfer.groupby("profile", sort=False).mean(numeric_only=True)
    lines += ["", "### λ from one session applied to another", "",
              f"Two `lambdacal` sessions per subject ({args.seeds} subjects): the mean "
              "absolute difference of their λ, the KKT residual of session 2 (RMS of "
              "dSa/dt − λ dSb/dt, m/s, mean of the axes) under its own λ, under session 1's "
              "and under λ = 0, and the shrug shoulder error (cm) with each session's λ.", "",
              "| profile | λ difference | residual, own λ | residual, other session's λ | "
              "residual, λ = 0 | shrug shoulder, λ 1 | shrug shoulder, λ 2 |",
              "|---|---|---|---|---|---|---|"]
    for profile, r in t.iterrows():
        lines.append(f"| {profile} | {_fmt(r['λ difference'])} | "
                     f"{_fmt(r['residual, own λ'], 4)} | "
                     f"{_fmt(r['residual, λ of the other session'], 4)} | "
                     f"{_fmt(r['residual, λ = 0'], 4)} | "
                     f"{_fmt(r['shrug shoulder, λ of session 1'])} | "
                     f"{_fmt(r['shrug shoulder, λ of session 2'])} |")
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=str(ROOT / "reports" / "benchmarks.md"))
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="1 seed, 25 Hz, noise 1")
    parser.add_argument("--no-speed", action="store_true")
    parser.add_argument("--no-recorder", action="store_true")
    args = parser.parse_args()
    rates, noises = ((25.0,), (1.0,)) if args.quick else ((25.0, 100.0), (0.5, 1.0, 2.0))
    if args.quick:
        args.seeds = 1
    t = time.perf_counter()
    acc = accuracy(args.seeds, rates, noises)
    print(f"accuracy: {time.perf_counter() - t:.0f} s", file=sys.stderr)
    drift_table = drift(1 if args.quick else args.seeds, 10.0)
    broad_table = broad()
    speed_result = None if args.no_speed else speed()
    load = None if args.no_recorder else recorder_load(2.0 if args.quick else 10.0)
    timing = rate_timing_table(args.seeds)
    # the targets' rows with twice the seeds: a ratio near 1 moves by 0.1-0.2 between sets
    # of 5 seeds (realistic rotation, forearm rotation, 25 Hz: 1.12 on seeds 0-4, 0.86 on
    # 5-20)
    matrix = realism_matrix(args.seeds, realistic_seeds=2 * args.seeds)
    ablated = ablation(args.seeds)
    t = time.perf_counter()
    axes = axes_calibration_table(2 * args.seeds, rates)
    coupling = humeral_coupling_table(2 * args.seeds)
    restrap = restrap_table(2 * args.seeds)
    lengths = length_table(2 * args.seeds)
    shoulder_reach = shoulder_reach_table(2 * args.seeds)
    lever = lever_axis_table(2 * args.seeds, rates)
    forearm_axis = forearm_axis_table(2 * args.seeds)
    lag_axes = lag_axes_table(2 * args.seeds)
    misfits = misfit_table(2 * args.seeds)
    miss_parts = miss_parts_table(2 * args.seeds)
    ranges = range_of_motion_table(2 * args.seeds)
    cycle_ranges = cycle_range_table(2 * args.seeds)
    repetitions = repetition_table(2 * args.seeds)
    print(f"axes calibration: {time.perf_counter() - t:.0f} s", file=sys.stderr)
    optical = optical_scores(args.seeds)
    calibration = statistics_calibration()
    t = time.perf_counter()
    zhou = {"table": zhou2008_table(args.seeds), "readings": zhou2008_readings(args.seeds),
            "transfer": lambda_transfer(args.seeds)}
    print(f"zhou2008: {time.perf_counter() - t:.0f} s", file=sys.stderr)
    replay = corruption_replay(2.0 if args.quick else 10.0)
    increments = increments_table(args.seeds)
    human = human_motion(args.seeds)
    t = time.perf_counter()
    six_d = six_d_table(2 * args.seeds, rates)
    print(f"6D: {time.perf_counter() - t:.0f} s", file=sys.stderr)
    qmt = qmt_table(2 * args.seeds)
    batch = dask_batch(4 if args.quick else 20)
    long = None if args.no_speed else long_tracking(4 if args.quick else 24)
    checked = None if args.no_speed else long_validation(
        2 if args.quick else 6, day_sessions=0 if args.quick else 144)
    if checked is not None:
        checked["c3d"] = c3d_validation(2 if args.quick else 6)
    imported = None if args.no_speed else long_import((0.25, 1) if args.quick else (1, 4))
    raw_imported = None if args.no_speed else xbus_import((2, 4) if args.quick else (10, 30))
    text = report(acc, broad_table, speed_result, args, drift_table, load, timing, replay,
                  real_captures(), matrix, optical, calibration, zhou, batch, increments,
                  human, long, checked, ablated, axes, imported, raw_imported, six_d,
                  coupling, restrap, lengths, misfits, ranges, cycle_ranges, repetitions,
                  qmt, shoulder_reach, lever, forearm_axis, lag_axes, miss_parts)
    Path(args.out).write_text(text)
    acc.to_csv(Path(args.out).with_suffix(".tsv"), sep="\t", index=False, float_format="%.5f")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
