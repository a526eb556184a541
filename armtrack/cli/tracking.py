"""Tracking subcommands of the ``armtrack`` CLI: ``track``, ``orientation``, ``summary``."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from armtrack.core.errors import ArmtrackError
from armtrack.io import bids, json_files
from armtrack.io.track_table import (
    track_outputs,
    track_sidecar_path,
    write_track_repetitions,
    write_track_sidecar,
)
from armtrack.io.tsv import write_array, write_frame, write_side_by_side
from armtrack.tracking import pipeline as tracking
from armtrack.tracking.orientation import RATE_TIMINGS

#: a tri-state option's words and what the library takes for each
AUTO_ON_OFF = {"auto": None, "on": True, "off": False}
RATE_TIMING_HELP = ("instant: a row's rates are the rate at its time (an idealised "
                    "simulator); interval: the mean over the sample period ending there (real "
                    "sensors' decimation filters). Default: the recording's SampleTiming "
                    "sidecar field, else interval")


INCREMENTS_HELP = ("what orientation estimation is fed: rate (the sampled rate of turn), "
                   "delta-q (the rate of the device's own DeltaQ over each period), delta-qv "
                   "(and DeltaV for the specific force). Default: delta-q when the recording "
                   "has DeltaQ channels (Xsens devices), else rate")


def _check_output(out: Path, sidecar: bool = False) -> Path:
    out = Path(out)
    for path in track_outputs(out) if sidecar else (out,):
        if path.exists():
            raise ArmtrackError(path, "exists already; not overwritten (remove it or choose "
                                "another --out)")
    if out.parent and not out.parent.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
    return out


def _cmd_track_dataset(args) -> int:
    from armtrack.reports.dataset_tracking import track_dataset

    if args.imu:
        raise ArmtrackError(args.imu, "give either one IMU recording or --all --data DATASET")
    if not args.data:
        raise ArmtrackError(None, "--all needs --data DATASET")
    if (args.lambda_file or args.shoulder or args.upper_arm_length or args.forearm_length
            or args.axes_file):
        raise ArmtrackError(None, "--all takes lengths from participants.tsv and each "
                            "subject's λ from its lambdacal recording; --lambda, --axes, "
                            "--shoulder and the length options apply to one recording")
    outcomes = track_dataset(args.data, args.out, method=args.method, subjects=args.subject,
                             jobs=args.jobs, scheduler=args.scheduler, progress=not args.quiet,
                             cluster=getattr(args, "cluster", None), axes_task=args.axes_from,
                             repetitions=args.repetitions)
    failed = [o for o in outcomes if not o.ok]
    for outcome in failed:
        print(f"sub-{outcome.label} failed: {outcome.error}")
    files = sum(len(o.value) for o in outcomes if o.ok)
    print(f"{len(outcomes) - len(failed)} of {len(outcomes)} subjects tracked "
          f"({files} recordings): {args.out}")
    if not args.quiet:
        _forearm_axis_note(args.method, (json_files.load(track_sidecar_path(f), "sidecar")
                                         .get("ForearmAxis") for o in outcomes if o.ok
                                         for f in o.value))
    return 1 if failed else 0


def _cmd_track(args) -> int:
    if args.all or args.data:
        return _cmd_track_dataset(args)
    if not args.imu:
        raise ArmtrackError(None, "track needs an IMU recording, or --all --data DATASET")
    if args.axes_from:
        raise ArmtrackError(None, "--axes-from applies to --all (one recording takes --axes)")
    if Path(args.out).suffix == ".json":
        raise ArmtrackError(args.out, "the track table's --out must not end in .json (its "
                            "sidecar is written beside it as .json)")
    out = _check_output(args.out, sidecar=True)
    upper, fore = tracking.segment_lengths(Path(args.imu), args.upper_arm_length,
                                           args.forearm_length)
    axes = _axes_calibration(args)
    window = _window_of(args)
    if window:
        if args.repetitions == "on":
            raise ArmtrackError(args.imu, "--repetitions on: a recording tracked in windows "
                                "is not cut into repetitions; track it whole (--window 0)")
        return _track_in_windows(args, out, upper, fore, window, axes)
    recording = bids.read_motion(args.imu)
    lam = None
    if args.lambda_file:
        from armtrack.tracking.lambda_calibration import LambdaCalibration

        lam = LambdaCalibration.load(args.lambda_file)
    mode = args.shoulder
    if mode is None and lam is not None:
        mode = "lambda"
    result = tracking.track(recording, upper, fore, method=args.method, shoulder_mode=mode,
                            lambda_calibration=lam, rate_timing=args.rate_timing,
                            increments=args.increments,
                            hinge_correction=AUTO_ON_OFF[args.hinge_correction],
                            relative_heading=AUTO_ON_OFF[args.relative_heading],
                            fit_axes=args.segment_frames == "elbow-axes", side=args.arm,
                            orientation_worker=getattr(args, "orientation_worker", None),
                            axes_calibration=axes)
    cut = result.repetitions(args.repetitions)
    write_side_by_side(out, result.columns_in_order(), tracking.TRACK_COLUMNS)
    sidecar = write_track_sidecar(out, result.sidecar(cut))
    repetitions = write_track_repetitions(out, cut.table())
    if not args.quiet:
        print(f"tracked {len(result.time)} samples ({recording.duration:.1f} s) of a "
              f"{result.info.side} arm with {args.method}: {out} ({sidecar.name}"
              f"{', ' + repetitions.name if repetitions else ''}); {cut.why}")
        _forearm_axis_note(args.method, [result.info.forearm_axis])
        _refused_axes_note(result.info)
    return 0


def _refused_axes_note(info: tracking.TrackInfo) -> None:
    """Say why the segment frames kept the sensor axes, where the elbow's fit was refused
    (one recording; a batch's sidecars say it each)."""
    if info.alignment_refused:
        print(f"note: the segment frames keep the sensor axes: {info.alignment_refused}")


def _forearm_axis_note(method: str, forearm_axes) -> None:
    """Say where the forearm's long axis was assumed (``armtrack`` only: the other methods
    always assume it), and what would find it; ``forearm_axes`` (an iterable of
    :attr:`~armtrack.tracking.pipeline.TrackInfo.forearm_axis`) is read only for
    ``armtrack``, so a batch's sidecars are not read back for the other methods."""
    if method != "armtrack":
        return
    forearm_axes = list(forearm_axes)
    assumed = sum(axis == tracking.FOREARM_AXIS_ASSUMED for axis in forearm_axes)
    if not assumed:
        return
    where = "" if len(forearm_axes) == 1 else f" ({assumed} of {len(forearm_axes)} recordings)"
    print(f"note{where}: {tracking.FOREARM_AXIS_HINT}")


def _window_of(args) -> float | str | None:
    """s of rows per window (``auto``: the default for the recording), or None to track
    it whole."""
    from armtrack.tracking import long_recordings

    whole = (args.method not in long_recordings.METHODS or args.lambda_file
             or args.shoulder == "lambda")
    if args.window is not None:
        if args.window < 0 or (0 < args.window < 10):
            raise ArmtrackError(None, f"--window {args.window:g}: give 0 (whole) or at least "
                                "10 s")
        if args.window and whole:
            raise ArmtrackError(None, f"--window: {args.method} with the λ estimator tracks a "
                                "recording whole")
        return args.window or None
    if whole:
        return None
    long = bids.motion_duration(args.imu) > long_recordings.WHOLE_RECORDING_DURATION
    return "auto" if long else None


def _write_blocks(out: Path, columns: list[str], blocks) -> int:
    """Write a table a block of rows (arrays (M, C)) at a time, to a ``.partial`` file renamed
    to ``out`` at the end (an interrupted run leaves no table); returns the rows written."""
    from armtrack.io.tsv import ArrayWriter

    partial = out.with_name(out.name + ".partial")
    if partial.exists():
        raise ArmtrackError(partial, "exists already (an interrupted run?); remove it")
    rows = 0
    try:
        with ArrayWriter(partial, columns) as writer:
            for block in blocks:
                writer.write(block)
                rows += len(block)
        partial.replace(out)
    finally:
        partial.unlink(missing_ok=True)
    return rows


def _axes_calibration(args):
    """The ``--axes`` file's calibration (None without one)."""
    if not args.axes_file:
        return None
    from armtrack.tracking.axes_calibration import AxesCalibration

    return AxesCalibration.load(args.axes_file)


#: why a recording tracked in windows has no repetitions
WINDOWED_REPETITIONS = ("tracked in windows: repetitions are cut only in a recording tracked "
                        "whole (--window 0)")


def _track_in_windows(args, out: Path, upper: float, fore: float, window: float,
                      axes=None) -> int:
    """``armtrack track`` of a long recording: windows written as they are done."""
    from armtrack.tracking import long_recordings, range_of_motion

    chunks = bids.iter_motion(args.imu, long_recordings.READ_ROWS)
    results = long_recordings.track_windows(
        chunks, upper, fore, args.method, shoulder_mode=args.shoulder,
        rate_timing=args.rate_timing, increments=args.increments,
        hinge_correction=AUTO_ON_OFF[args.hinge_correction],
        relative_heading=AUTO_ON_OFF[args.relative_heading],
        window=None if window == "auto" else window, progress=not args.quiet,
        fit_axes=args.segment_frames == "elbow-axes", side=args.arm,
        orientation_worker=getattr(args, "orientation_worker", None), axes_calibration=axes)
    last, ranges = [], [None]

    def blocks():
        for result in results:
            last[:] = [result.info]
            ranges[0] = range_of_motion.arm_range_sums(
                result.elbow_flexion, result.forearm_rotation, result.shoulder_angles,
                ranges[0])
            yield result.to_array()

    rows = _write_blocks(out, tracking.TRACK_COLUMNS, blocks())
    sidecar = write_track_sidecar(out, {**last[0].sidecar(), "RangeOfMotion":
                                        range_of_motion.ranges_record(
                                            range_of_motion.summed_ranges(ranges[0])),
                                        "Repetitions": {"Count": 0, "CutOn": None,
                                                        "Why": WINDOWED_REPETITIONS}})
    if not args.quiet:
        print(f"tracked {rows} samples of a {last[0].side} arm in windows with "
              f"{args.method}: {out} ({sidecar.name})")
        _forearm_axis_note(args.method, [last[0].forearm_axis])
        _refused_axes_note(last[0])
    return 0


def _cmd_calibrate_lambda(args) -> int:
    out = Path(args.out)
    if out.exists():
        raise ArmtrackError(out, "exists already; not overwritten")
    recording = bids.read_motion(args.imu)
    upper, fore = tracking.segment_lengths(Path(args.imu), args.upper_arm_length,
                                           args.forearm_length)
    calibration = tracking.calibrate_lambda(recording, upper, fore, degree=args.degree)
    calibration.save(out)
    lam = ", ".join(f"{v:.3f}" for v in calibration.lam)
    print(f"λ = diag({lam}) from {calibration.repetitions} repetitions: {out}")
    return 0


ORIENTATION_COLUMNS = ["time", "qw", "qx", "qy", "qz"]


def _cmd_calibrate_axes(args) -> int:
    out = Path(args.out)
    if out.exists():
        raise ArmtrackError(out, "exists already; not overwritten")
    recording = bids.read_motion(args.imu)
    humeral = None if args.humeral_rotation is None else bids.read_motion(args.humeral_rotation)
    calibration = tracking.calibrate_axes(recording, side=args.arm,
                                          rate_timing=args.rate_timing,
                                          increments=args.increments,
                                          humeral_rotation=humeral)
    calibration.save(out)
    flexion_sd, pronation_sd = calibration.axis_sd_deg
    upper = ""
    if calibration.upper_arm_axis is not None:
        upper = (f"; the upper arm's long axis to {calibration.upper_arm_axis_sd_deg:.1f} deg "
                 "from the humeral rotation (a swing with the rotation of "
                 f"{100 * calibration.upper_arm_swing:.0f} % taken out)")
    print(f"elbow axes of a {calibration.side} arm from {calibration.samples} samples: "
          f"pronation axis to {pronation_sd:.1f} deg, flexion axis to {flexion_sd:.1f} deg "
          f"(the recordings tracked with it refine them where they show them){upper}: {out}")
    return 0


def _only_imu(path, recording: bids.Recording) -> str:
    """The recording's one IMU (a tracked point with GYRO); ArmtrackError with several."""
    imus = sorted(n for n, p in recording.points.items() if p.gyr is not None)
    if len(imus) != 1:
        raise ArmtrackError(path, f"several tracked points ({', '.join(imus)}); choose one "
                            "with --point")
    return imus[0]


def _orientation_in_chunks(args, out: Path) -> int:
    """``armtrack orientation`` of a long recording, in bounded memory."""
    from armtrack.tracking import long_recordings

    point_name = args.point or _only_imu(args.imu, next(iter(bids.iter_motion(args.imu,
                                                                             1000))))
    blocks = long_recordings.orientation_rows(
        bids.iter_motion(args.imu, long_recordings.READ_ROWS), point_name, args.method,
        rate_timing=args.rate_timing, increments=args.increments, progress=not args.quiet)
    _write_blocks(out, ORIENTATION_COLUMNS,
                  (np.column_stack([block.time, block.quat]) for block in blocks))
    if not args.quiet:
        print(f"orientation of {point_name} ({args.method}, chunk by chunk): {out}")
    return 0


def _cmd_orientation(args) -> int:
    from armtrack.tracking import long_recordings, orientation

    out = _check_output(args.out)
    chunked = args.method in long_recordings.ORIENTATION_METHODS and (
        args.chunked or bids.motion_duration(args.imu)
        > long_recordings.WHOLE_RECORDING_DURATION)
    if chunked:
        return _orientation_in_chunks(args, out)
    if args.chunked:
        raise ArmtrackError(None, f"--chunked: {args.method} runs on the whole recording "
                            f"(chunk by chunk: {', '.join(long_recordings.ORIENTATION_METHODS)})")
    recording = bids.read_motion(args.imu)
    point_name = args.point or _only_imu(args.imu, recording)
    tracking.check_imu(recording, points=(point_name,))
    point = recording.points[point_name]
    feed = tracking.increments_of(recording, args.increments)
    acc, gyr, mag, _ = tracking.sensor_arrays(point, recording.sampling_frequency,
                                               str(args.imu), feed)
    if args.method == "vqf" and mag is None:
        warnings.warn(f"{args.imu}: no magnetometer; 6D orientation (heading arbitrary)",
                      stacklevel=1)
    quat = orientation.estimate_orientation(gyr, acc, mag, recording.sampling_frequency,
                                            method=args.method,
                                            rate_timing=tracking.rate_timing_of(
                                                recording, args.rate_timing, feed))
    frame = pd.DataFrame(np.column_stack([recording.time, quat]), columns=ORIENTATION_COLUMNS)
    write_frame(out, frame)
    if not args.quiet:
        print(f"orientation of {point_name} ({args.method}): {out}")
    return 0


def add_commands(sub) -> None:
    """Register the tracking subcommands on an argparse subparsers object."""
    from armtrack.tracking.orientation import METHODS as ORIENTATION_METHODS

    tr = sub.add_parser("track", help="track the arm through a two-IMU BIDS-Motion recording",
                        description="Writes time, wrist/elbow/shoulder x y z (m), "
                        "elbow_flexion and forearm_rotation (deg), then ISB shoulder angles.")
    tr.add_argument("imu", metavar="IMU_MOTION_TSV", nargs="?",
                    help="*_tracksys-imu_motion.tsv (or --all --data DATASET)")
    tr.add_argument("--all", action="store_true", help="every IMU recording of every subject "
                    "of --data, one task per subject; --out is then a folder")
    tr.add_argument("--data", metavar="DATASET", help="BIDS-Motion dataset for --all")
    tr.add_argument("--subject", action="append", help="with --all: only this subject "
                    "(repeatable)")
    tr.add_argument("--jobs", type=int, default=1,
                    help="with --all: worker processes of a local Dask cluster (default 1)")
    tr.add_argument("--scheduler", metavar="ADDRESS", help="with --all: an existing Dask "
                    "cluster (tcp://host:port) whose workers see the dataset and --out")
    tr.add_argument("--upper-arm-length", type=float, metavar="M",
                    help="m (default: participants.tsv)")
    tr.add_argument("--forearm-length", type=float, metavar="M",
                    help="m (default: participants.tsv)")
    tr.add_argument("--method", default=tracking.DEFAULT_METHOD, choices=tracking.METHODS,
                    help=f"default {tracking.DEFAULT_METHOD}; zhou2008 = the paper's pipeline")
    tr.add_argument("--lambda", dest="lambda_file", metavar="LAMBDA.json",
                    help="λ calibration for the paper's shoulder estimator")
    tr.add_argument("--shoulder", choices=tracking.SHOULDER_MODES,
                    help="shoulder translation: estimate (armtrack default), lambda (paper, "
                    "zhou2008 default, needs --lambda), fixed (vqf default)")
    tr.add_argument("--rate-timing", choices=RATE_TIMINGS, help=RATE_TIMING_HELP)
    tr.add_argument("--increments", choices=tracking.INCREMENT_SOURCES, help=INCREMENTS_HELP)
    tr.add_argument("--relative-heading", choices=tuple(AUTO_ON_OFF), default="auto",
                    help="armtrack: bring the forearm's heading onto the upper arm's by the "
                    "elbow's constraint, window by window; auto (default): only without a "
                    "magnetometer, where each sensor keeps a heading of its own")
    tr.add_argument("--hinge-correction", choices=tuple(AUTO_ON_OFF), default="auto",
                    help="armtrack: correct the forearm's heading by the hinge constraint's "
                    "smooth correction; auto (default): only without a magnetometer, where "
                    "the relative heading was not found (a real elbow is no exact hinge, "
                    "and with a magnetometer the headings need no help)")
    tr.add_argument("--segment-frames", choices=("elbow-axes", "rolls"), default="elbow-axes",
                    help="armtrack: set the segment frames from the elbow's flexion and "
                    "pronation axes fitted to the motion where the fit holds (default), or "
                    "keep each sensor's x axis as its bone (rolls only)")
    tr.add_argument("--arm", choices=("right", "left"),
                    help="the arm tracked (default: the recording's sidecar field TrackedArm "
                    "or participants.tsv column arm, else right with a warning)")
    tr.add_argument("--axes", dest="axes_file", metavar="AXES.json",
                    help="armtrack: the elbow's axes from a calibration recording of the same "
                    "subject and arm, sensors not moved since (armtrack calibrate-axes)")
    tr.add_argument("--axes-from", metavar="TASK[,HUMERAL_TASK]",
                    help="with --all: calibrate each subject's elbow axes on its recording of "
                    "TASK (e.g. rotation: the forearm turns), and the upper arm's long axis on "
                    "its HUMERAL_TASK recording where given (e.g. humeralrotation; "
                    "calibrate-axes --humeral-rotation), and track all its recordings with "
                    "them; for datasets recorded as one visit per subject, straps untouched")
    tr.add_argument("--window", type=float, metavar="S",
                    help="track in windows writing S s of rows each, in bounded memory, with "
                    "the same result (default: the whole recording up to 75 min, windows "
                    "beyond; 0: always whole)")
    tr.add_argument("--repetitions", choices=("auto", "on", "off"), default="auto",
                    help="cut the recording into repetitions and table each one's range of "
                    "motion beside the track table (OUT_repetitions.tsv; auto: a recording "
                    "of up to 30 min tracked whole)")
    tr.add_argument("--out", required=True, metavar="OUT.tsv",
                    help="the track table (a folder with --all)")
    tr.add_argument("--quiet", action="store_true")
    tr.set_defaults(func=_cmd_track)

    cal = sub.add_parser("calibrate-lambda", help="fit the paper's λ on a calibration "
                         "recording (shoulder still, ~20 repetitions)")
    cal.add_argument("imu", metavar="CAL_IMU_TSV")
    cal.add_argument("--upper-arm-length", type=float, metavar="M")
    cal.add_argument("--forearm-length", type=float, metavar="M")
    cal.add_argument("--degree", type=int, default=3, help="polynomial degree (default 3)")
    cal.add_argument("--out", required=True, metavar="LAMBDA.json")
    cal.set_defaults(func=_cmd_calibrate_lambda)

    axes = sub.add_parser("calibrate-axes", help="fit the elbow's flexion and pronation axes "
                          "on a calibration recording (elbow flexed, forearm rotated a few "
                          "times), for the recordings made after it with the same straps")
    axes.add_argument("imu", metavar="CAL_IMU_TSV")
    axes.add_argument("--arm", choices=("right", "left"),
                      help="as for track (default: the sidecar or participants.tsv)")
    axes.add_argument("--rate-timing", choices=RATE_TIMINGS, help=RATE_TIMING_HELP)
    axes.add_argument("--increments", choices=tracking.INCREMENT_SOURCES,
                      help=INCREMENTS_HELP)
    axes.add_argument("--humeral-rotation", metavar="HUM_IMU_TSV",
                      help="the shoulder's internal/external rotation test with the same "
                      "straps (upper arm at the side, elbow at 90 deg, forearm swung in and "
                      "out): also find the upper arm's long axis, the other half of a "
                      "strap's flexion offset")
    axes.add_argument("--out", required=True, metavar="AXES.json")
    axes.set_defaults(func=_cmd_calibrate_axes)

    ori = sub.add_parser("orientation", help="orientation of one IMU (time qw qx qy qz)")
    ori.add_argument("imu", metavar="IMU_MOTION_TSV")
    ori.add_argument("--point", help="tracked point (needed when the file has several)")
    ori.add_argument("--method", default="vqf", choices=ORIENTATION_METHODS)
    ori.add_argument("--rate-timing", choices=RATE_TIMINGS, help=RATE_TIMING_HELP)
    ori.add_argument("--increments", choices=tracking.INCREMENT_SOURCES, help=INCREMENTS_HELP)
    ori.add_argument("--chunked", action="store_true",
                     help="vqf, vqf6d: read and filter chunk by chunk in bounded memory, "
                     "with the same result (default beyond 75 min)")
    ori.add_argument("--out", required=True, metavar="OUT.tsv")
    ori.add_argument("--quiet", action="store_true")
    ori.set_defaults(func=_cmd_orientation)

    dec = sub.add_parser("xbus-decode", help="decode a raw Xbus byte log into a TSV")
    dec.add_argument("file", metavar="FILE.bin")
    dec.add_argument("--out", required=True, metavar="OUT.tsv")
    dec.set_defaults(func=_cmd_xbus_decode)

    imp = sub.add_parser("import", help="import files from other software")
    kinds = imp.add_subparsers(dest="kind", required=True)
    for kind, help_text, metavar, command in (
            ("mtmanager", "Xsens MT Manager ASCII exports (one per sensor)", "FILE.txt",
             _cmd_import_mtmanager),
            ("xbus", "raw Xbus byte logs (a recorder's sourcedata logs or MTi captures), one "
             "per sensor, through the live decoding path", "FILE.bin", _cmd_import_xbus)):
        importer = kinds.add_parser(kind, help=help_text)
        importer.add_argument("files", nargs="+", metavar=metavar)
        importer.add_argument("--out", required=True, metavar="DATASET")
        importer.add_argument("--subject", default="01")
        importer.add_argument("--task", default="imported")
        importer.add_argument("--points", help="tracked point names, comma separated "
                              "(default: upper_arm,forearm for two files)")
        importer.add_argument("--arm", choices=("right", "left"), help="the arm the sensors "
                              "were on (the sidecar's TrackedArm)")
        importer.add_argument("--upper-arm-length", type=float, metavar="M",
                              help="the subject's shoulder-to-elbow length, m, added to "
                              "participants.tsv")
        importer.add_argument("--forearm-length", type=float, metavar="M",
                              help="elbow to wrist centre, m, added to participants.tsv")
        importer.set_defaults(func=command)
    optical = kinds.add_parser("markers", help="a lab's optical recording (C3D, TRC, CODA-style "
                               "TSV/CSV) as the dataset's BIDS-Motion optical recording of "
                               "the subject and task, every marker kept")
    optical.add_argument("file", metavar="FILE.c3d")
    optical.add_argument("--out", required=True, metavar="DATASET")
    optical.add_argument("--subject", default="01")
    optical.add_argument("--task", default="imported", help="the task of the IMU recording "
                         "it validates (default imported)")
    optical.add_argument("--arm", choices=("right", "left"), help="the arm the markers are on "
                         "(the sidecar's TrackedArm)")
    optical.set_defaults(func=_cmd_import_markers)

    summ = sub.add_parser("summary", help="track every IMU recording of a dataset and "
                          "tabulate the errors against the simulation truth (recordings "
                          "without one are tracked and counted; against optical markers: "
                          "validate, report)")
    summ.add_argument("dataset", metavar="DATASET")
    summ.add_argument("--method", action="append", choices=tracking.METHODS,
                      help="method(s) to run (default: all)")
    summ.add_argument("--out", metavar="SUMMARY.tsv", help="also write the table here")
    summ.set_defaults(func=_cmd_summary)


def _cmd_xbus_decode(args) -> int:
    from armtrack.io.importers import decode_xbus_file

    out = _check_output(args.out)
    table, parser = decode_xbus_file(args.file)
    write_array(out, table.to_numpy(dtype=float), list(table.columns))
    print(f"{len(table)} packets, {parser.checksum_errors} checksum errors, "
          f"{parser.skipped_bytes} bytes skipped: {out}")
    return 0


def _participant_lengths(args) -> dict:
    """An import's ``--upper-arm-length`` / ``--forearm-length`` (m), checked against the
    dataset's participants.tsv before anything is imported."""
    lengths = {"upper_arm_length": args.upper_arm_length,
               "forearm_length": args.forearm_length}
    bids.participant_update(args.out, args.subject, **lengths)
    return lengths


def _cmd_import_mtmanager(args) -> int:
    from armtrack.io.importers import import_mtmanager

    points = args.points.split(",") if args.points else None
    lengths = _participant_lengths(args)
    path = import_mtmanager(args.files, args.out, subject=args.subject, task=args.task,
                            points=points, arm=args.arm, progress=None)
    bids.record_participant(args.out, args.subject, **lengths)
    print(f"imported: {path}")
    return 0


def _cmd_import_markers(args) -> int:
    import json

    from armtrack.io.importers import import_markers

    path = import_markers(args.file, args.out, subject=args.subject, task=args.task,
                          arm=args.arm, progress=None)
    meta = json.loads(bids.sidecar_paths(path)[1].read_text())
    print(f"imported {meta['TrackedPointsCount']} markers, {meta['RecordingDuration']:.2f} s "
          f"at {meta['SamplingFrequency']:g} Hz: {path}")
    return 0


def _cmd_import_xbus(args) -> int:
    import json

    from armtrack.acquire.replay import import_xbus

    points = args.points.split(",") if args.points else None
    lengths = _participant_lengths(args)
    path = import_xbus(args.files, args.out, subject=args.subject, task=args.task,
                       points=points, progress=None, arm=args.arm)
    bids.record_participant(args.out, args.subject, **lengths)
    meta = json.loads(bids.sidecar_paths(path)[1].read_text())
    print(f"imported {meta['RecordingDuration']:.2f} s at {meta['SamplingFrequency']:g} Hz, "
          f"missing rows {meta['MissingSamples']}: {path}")
    return 0


def _cmd_summary(args) -> int:
    from armtrack.reports.summary import summarise_dataset

    table = summarise_dataset(Path(args.dataset), methods=args.method or list(tracking.METHODS))
    with pd.option_context("display.width", 200, "display.max_rows", 500):
        print(table.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(args.out, sep="\t", index=False, float_format="%.4f")
        print(f"written: {args.out}")
    return 0
