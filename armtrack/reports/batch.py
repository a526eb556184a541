"""Per-subject reports: the steps the notebooks call, and the papermill batch.

The notebooks in ``notebooks/`` are thin: each calls one ``step_*`` function here with its
parameters, shows what it returns, and the step writes the files the batch needs
(JSON/TSV) into the subject's output folder.  :func:`run_batch` executes the notebooks per
subject with papermill (in parallel processes), keeps the executed ``.ipynb``, renders HTML
with the inputs hidden and writes ``index.html`` with a study summary: the paper's Tables
1-5 over all subjects beside the published numbers.
"""

from __future__ import annotations

import html
import json
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from armtrack.core.errors import ArmtrackError, quietly
from armtrack.io import bids
from armtrack.io.track_table import track_outputs, write_track_repetitions
from armtrack.reports.cluster import run_tasks
from armtrack.reports.summary import track_for_tables
from armtrack.tracking import pipeline as tracking
from armtrack.tracking.range_of_motion import ranges_record
from armtrack.tracking.repetitions import REPETITION_COLUMNS, Repetitions
from armtrack.validation import designed_paths

#: the notebooks of a source checkout; an installed wheel carries them in
#: ``<prefix>/share/armtrack/notebooks`` (pyproject's data-files)
SOURCE_NOTEBOOKS = Path(__file__).resolve().parents[2] / "notebooks"
INSTALLED_NOTEBOOKS = Path(sys.prefix) / "share" / "armtrack" / "notebooks"


def notebook_dir() -> Path:
    """Where the report notebooks are: the source checkout's, else the installed copy."""
    for folder in (SOURCE_NOTEBOOKS, INSTALLED_NOTEBOOKS):
        if all((folder / f"{name}.ipynb").exists() for name in BATCH_NOTEBOOKS):
            return folder
    raise ArmtrackError(SOURCE_NOTEBOOKS, f"report notebooks not found (nor in "
                        f"{INSTALLED_NOTEBOOKS}); reinstall armtrack")


#: notebooks the batch runs per subject, in order
BATCH_NOTEBOOKS = ("02_calibrate_lambda", "03_track", "04_validate_optical", "05_designed_paths")
OPTICAL_TASKS = ("reaching", "shrugging", "rotation")
DESIGNED_TASKS = ("circle", "rectangle")


def subject_lengths(dataset: str | Path, subject: str) -> tuple[float, float]:
    """Segment lengths of a subject from ``participants.tsv``, m."""
    table = bids.read_participants(dataset)
    if subject not in table.index:
        raise ArmtrackError(Path(dataset) / "participants.tsv", f"no row for sub-{subject}")
    return (float(table.loc[subject, "upper_arm_length"]),
            float(table.loc[subject, "forearm_length"]))


def _imu(dataset, subject, task):
    files = bids.find_recordings(dataset, subject=subject, task=task, tracking_system="imu")
    if not files:
        raise ArmtrackError(dataset, f"no IMU recording of sub-{subject} task {task}")
    return files[0]


def _lambda(out_dir: Path, subject: str):
    from armtrack.tracking.lambda_calibration import LambdaCalibration

    path = Path(out_dir) / f"sub-{subject}_lambda.json"
    return LambdaCalibration.load(path) if path.exists() else None


def _track(dataset, subject, task, method, out_dir, axes_file=None):
    recording = bids.read_motion(_imu(dataset, subject, task))
    lam = _lambda(out_dir, subject) if method == "zhou2008" else None
    axes = None
    if axes_file:
        from armtrack.tracking.axes_calibration import AxesCalibration

        axes = AxesCalibration.load(axes_file)
    return recording, track_for_tables(recording, subject_lengths(dataset, subject), method,
                                       lam, task, axes_calibration=axes)


def step_calibrate_lambda(dataset, subject, out_dir, method: str = "zhou2008"):
    """Fit the paper's λ on the subject's ``lambdacal`` session with ``method``'s
    orientations; writes ``sub-XX_lambda.json``; returns the
    :class:`~armtrack.tracking.lambda_calibration.LambdaCalibration`."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    recording = bids.read_motion(_imu(dataset, subject, "lambdacal"))
    calibration = quietly(tracking.calibrate_lambda, recording,
                          *subject_lengths(dataset, subject), method=method)
    target = out_dir / f"sub-{subject}_lambda.json"
    target.unlink(missing_ok=True)  # the batch's own output, regenerated
    calibration.save(target)
    return calibration


def check_axes_task(axes_task: str | None, method: str) -> None:
    """Refuse (ArmtrackError) a batch's axes calibration (``--axes-from``) for a method other
    than ``armtrack``, before any work."""
    if axes_task and method != "armtrack":
        raise ArmtrackError(None, "an axes calibration (--axes-from) sets the segment frames "
                            f"of the armtrack method, not of {method}")


def axes_tasks(axes_task: str) -> tuple[str, str | None]:
    """The tasks of an ``--axes-from`` value ``TASK[,HUMERAL_TASK]``: the recording the
    elbow's axes are calibrated on, and the humeral rotation recording that adds the upper
    arm's long axis (None: none)."""
    elbow_task, _, humeral_task = axes_task.partition(",")
    return elbow_task.strip(), (humeral_task.strip() or None)


def subject_axes_calibration(dataset, subject: str, task: str):
    """The subject's elbow axes calibrated on its IMU recording of ``task``
    (:func:`armtrack.tracking.pipeline.calibrate_axes`, warnings silenced); ``task`` may
    name a humeral rotation recording too, ``rotation,humeralrotation`` (:func:`axes_tasks`),
    which adds the upper arm's long axis.  ArmtrackError where the subject has no such
    recording or a calibration is refused (a recording where the forearm, or the humerus,
    hardly rotates)."""
    elbow_task, humeral_task = axes_tasks(task)
    elbow = _calibration_recording(dataset, subject, elbow_task, "the elbow's axes")
    humeral = (_calibration_recording(dataset, subject, humeral_task, "the upper arm's axis")
               if humeral_task else None)
    return quietly(tracking.calibrate_axes, elbow, humeral_rotation=humeral)


def _calibration_recording(dataset, subject: str, task: str, what: str) -> bids.Recording:
    """The subject's IMU recording of ``task``; ArmtrackError naming the path without one."""
    path = bids.motion_path(dataset, subject, task, "imu")
    if not path.exists():
        raise ArmtrackError(path, f"no {task} recording to calibrate {what} on (--axes-from)")
    return bids.read_motion(path)


def axes_file_of(out_dir, subject: str) -> Path:
    """Where the batch keeps the subject's axes calibration: ``sub-XX_axes.json``."""
    return Path(out_dir) / f"sub-{subject}_axes.json"


@dataclass
class AxesStep:
    """The elbow's axes from a calibration recording, as the tracking notebook shows them.

    Attributes
    ----------
    calibration : AxesCalibration
        The axes (sensor frames) and their covariances.
    summary : DataFrame
        One row per item: the task, samples, the axes (sensor frames), their standard errors
        (deg), the constraint's RMS (deg) and the halves' disagreement (deg).
    file : Path
        The calibration written (``sub-XX_axes.json``), the ``axes_file`` of the subject's
        other notebooks.
    """

    calibration: object
    summary: pd.DataFrame
    file: Path


def step_calibrate_axes(dataset, subject: str, task: str, out_dir) -> AxesStep:
    """Calibrate the subject's elbow axes on its ``task`` recording (a visit whose straps
    stayed on: the forearm rotation test, say); writes ``sub-XX_axes.json`` into
    ``out_dir``."""
    calibration = subject_axes_calibration(dataset, subject, task)
    target = axes_file_of(out_dir, subject)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.unlink(missing_ok=True)  # the batch's own output, regenerated
    calibration.save(target)
    flexion_sd, pronation_sd = calibration.axis_sd_deg
    elbow_task, humeral_task = axes_tasks(task)
    summary = {"calibrated on": f"task {elbow_task} ({calibration.samples} samples)",
               "arm": calibration.side,
               "flexion axis (upper-arm sensor frame)": np.round(calibration.flexion_axis, 4),
               "pronation axis (forearm sensor frame)": np.round(calibration.pronation_axis, 4),
               "flexion axis known to (deg)": round(flexion_sd, 2),
               "pronation axis known to (deg)": round(pronation_sd, 2),
               "elbow constraint's RMS (deg)": round(calibration.residual_deg, 2),
               "halves disagree by (deg)": round(calibration.halves_disagree_deg, 2)}
    if calibration.upper_arm_axis is not None:
        summary.update({
            "upper arm's long axis (upper-arm sensor frame)": np.round(
                calibration.upper_arm_axis, 4),
            "upper arm's long axis known to (deg)": round(calibration.upper_arm_axis_sd_deg, 2),
            "swing with the rotation taken out (%)": (
                "n/a" if calibration.upper_arm_swing is None
                else round(100 * calibration.upper_arm_swing, 1)),
            "upper arm's axis from": f"task {humeral_task}"})
    else:
        summary["upper arm's long axis"] = "sensor x axis (no humeral rotation recording)"
    summary["file"] = target.name
    table = pd.DataFrame({"value": pd.Series(summary, dtype=object)})
    return AxesStep(calibration, table, target)


@dataclass
class TrackStep:
    """One tracked session as the tracking notebook shows it.

    Attributes
    ----------
    recording : bids.Recording
        The IMU recording (SI units).
    result : TrackResult
        Positions, angles, orientations and each stage's diagnostics.
    summary : DataFrame
        One row per calibration item and value (written as JSON beside the track file).
    file : Path
        The track TSV written.
    repetitions : Repetitions, optional
        The session's repetitions and each one's range of motion
        (:meth:`armtrack.tracking.pipeline.TrackResult.repetitions`).
    """

    recording: bids.Recording
    result: tracking.TrackResult
    summary: pd.DataFrame
    file: Path
    repetitions: Repetitions | None = None

    def euler(self, segment: str) -> np.ndarray:
        """Euler angles (x-y-z, deg, unwrapped over time) of ``upper_arm`` or ``forearm``,
        (N, 3); NaN where the orientation is unknown."""
        from armtrack.core.rotations import to_rotation

        q = getattr(self.result, segment)
        ok = np.all(np.isfinite(q), axis=1)
        values = np.full((len(q), 3), np.nan)
        values[ok] = np.rad2deg(to_rotation(q[ok]).as_euler("xyz"))
        return np.unwrap(values, axis=0, period=360)

    def x_axis_from_down(self) -> dict[str, float]:
        """rad, by sensor: the angle of its x axis from the downward vertical in the static
        start (:attr:`armtrack.tracking.calibration.StartWindow.x_axis_from_down`; 0 for a
        sensor along a hanging bone)."""
        from armtrack.tracking.calibration import start_window

        fs = self.recording.sampling_frequency
        return {name: start_window(point.gyr, point.acc, fs).x_axis_from_down
                for name, point in self.recording.points.items()
                if name in ("upper_arm", "forearm")}

    def elbow_constraint_misfit(self) -> np.ndarray:
        """rad (N,): how far the tracked forearm leaves the plane its elbow flexes in
        (:func:`armtrack.tracking.kinematics.elbow_constraint_misfit`)."""
        from armtrack.tracking.kinematics import elbow_constraint_misfit

        return elbow_constraint_misfit(self.result.upper_arm, self.result.forearm)

    def angles(self) -> pd.DataFrame:
        """The joint angles (deg) indexed by time (s): elbow flexion, forearm rotation and
        the ISB shoulder angles, columns named as
        :data:`armtrack.tracking.range_of_motion.ANGLE_NAMES`."""
        from armtrack.tracking.range_of_motion import ANGLE_NAMES

        result = self.result
        values = np.rad2deg(np.column_stack([result.elbow_flexion, result.forearm_rotation,
                                             result.shoulder_angles]))
        return pd.DataFrame(values, columns=list(ANGLE_NAMES),
                            index=pd.Index(result.time, name="time (s)"))

    def range_of_motion(self) -> pd.DataFrame:
        """Each angle's range of motion over the recording (deg): its least and greatest
        value and the arc between them, and the samples they were taken over
        (:func:`armtrack.tracking.range_of_motion.arm_range_of_motion`), one row per
        angle."""
        ranges = self.result.range_of_motion()
        return pd.DataFrame(
            {"least (deg)": [np.rad2deg(r.minimum) for r in ranges],
             "greatest (deg)": [np.rad2deg(r.maximum) for r in ranges],
             "range (deg)": [np.rad2deg(r.extent) for r in ranges],
             "samples": [r.samples for r in ranges]},
            index=pd.Index([r.angle for r in ranges], name="angle")).round(1)


    def repetition_ranges(self) -> pd.DataFrame:
        """Each repetition's start and stop (s) and each angle's range of motion in it
        (deg), one row per repetition (numbered from 1); empty without repetitions."""
        table = self.repetitions.table() if self.repetitions is not None else pd.DataFrame(
            columns=REPETITION_COLUMNS)
        if table.empty:
            return pd.DataFrame()
        times = table.groupby("repetition")[["start", "stop"]].first().rename(
            columns={"start": "start (s)", "stop": "stop (s)"})
        ranges = table.pivot(index="repetition", columns="angle", values="range")[
            list(dict.fromkeys(table.angle))].add_suffix(" range (deg)")
        return times.join(ranges).round(1)


def track_file(out_dir, subject: str, task: str, method: str) -> Path:
    """The track TSV :func:`step_track` writes for a session (its JSON summary beside it,
    ``.json``); ``task`` ``*`` gives the glob pattern of a subject's."""
    return Path(out_dir) / f"sub-{subject}_task-{task}_{method}_track.tsv"


def _gyro_bias_note(info: tracking.TrackInfo) -> str:
    """The static start's gyroscope biases taken off before VQF, deg/s per sensor (their
    size), or why none was."""
    if info.method != "armtrack":
        return f"none ({info.method} takes the rates as they are)"
    if not info.gyro_bias:
        return "none (the start was not still)"
    return ", ".join(f"{name} {size:.2f}" for name, size in info.gyro_bias_sizes.items())


def step_track(dataset, subject, task, method, out_dir, axes_file=None) -> TrackStep:
    """Track one session; writes the track TSV and a JSON summary beside it.
    ``axes_file``: an ``armtrack calibrate-axes`` file of the subject's straps (optional)."""
    from armtrack.io.tsv import write_side_by_side

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    recording, result = _track(dataset, subject, task, method, out_dir, axes_file)
    target = track_file(out_dir, subject, task, method)
    for earlier in track_outputs(target):  # this step's own outputs of an earlier run
        earlier.unlink(missing_ok=True)
    write_side_by_side(target, result.columns_in_order(), tracking.TRACK_COLUMNS)
    cut = result.repetitions("auto")
    write_track_repetitions(target, cut.table())
    info = result.info
    summary = {"samples": len(result.time), "duration (s)": recording.duration,
               "method": method, "shoulder": info.shoulder,
               "upper-arm sensor roll (deg)": round(float(np.rad2deg(info.upper_arm_roll)), 2),
               "forearm sensor roll (deg)": round(float(np.rad2deg(info.forearm_roll)), 2),
               "upper-arm roll found from": info.roll_source,
               "arm": info.side,
               "segment frames from": info.alignment,
               **({"elbow axes not used because": info.alignment_refused}
                  if info.alignment_refused else {}),
               "forearm's long axis from": info.forearm_axis,
               "upper arm's long axis from": info.upper_arm_axis,
               **({"upper arm's long axis turned by (deg)": round(
                   float(np.rad2deg(info.upper_arm_lever.used)), 2)}
                  if info.upper_arm_axis == tracking.UPPER_ARM_AXIS_FROM_ACCELERATIONS else {}),
               "upper-arm skin's missed twist (rad per rad)": round(info.upper_arm_skin_twist, 3),
               "gyroscope bias taken off (deg/s)": _gyro_bias_note(info),
               "largest heading correction (deg)":
                   round(float(np.rad2deg(info.max_heading_correction)), 2),
               "repetitions": cut.why,
               "file": target.name}
    if info.shoulder_fits:
        summary["shoulder path from"] = ", ".join(sorted({f.mode for f in info.shoulder_fits}))
        summary["shoulder acceleration explained by the path"] = round(
            max(f.fit for f in info.shoulder_fits), 2)
    table = pd.DataFrame({"value": pd.Series(summary, dtype=object)})
    # the study report's table of ranges reads them here (the notebook tables them apart)
    ranges = {RANGES_KEY: ranges_record(result.range_of_motion()),
              REPETITIONS_KEY: cut.record()}
    target.with_suffix(".json").write_text(json.dumps(summary | ranges, indent=2) + "\n")
    return TrackStep(recording, result, table, target, cut)


def step_validate(dataset, subject, tasks, method, out_dir, axes_file=None, *,
                  markers: dict | None = None, labels: dict | None = None) -> dict:
    """Track and validate each optical task; writes ``<task>/positions.tsv`` etc.
    ``axes_file``: as :func:`step_track`'s; ``markers``: joint centre to marker label (or
    ``A+B`` for a midpoint), ``labels``: landmark to marker label, as ``armtrack validate
    --markers`` and ``--labels`` (a lab's marker set; the model's labels without)."""
    from armtrack.io.markers import read_markers
    from armtrack.reports.validation_files import validation_outputs, write_validation
    from armtrack.validation import validate
    from armtrack.validation.joint_centres import marker_labels

    out_dir = Path(out_dir)
    results = {}
    for task in tasks:
        optical = bids.find_recordings(dataset, subject=subject, task=task,
                                       tracking_system="optical")
        if not optical:
            continue
        tracked = step_track(dataset, subject, task, method, out_dir, axes_file)
        check = quietly(validate.validate, tracked.result,
                        read_markers(optical[0], marker_labels(labels, markers)),
                        direct=markers, labels=labels, test=task)
        folder = out_dir / f"{task}_{method}"
        for name in validation_outputs():  # the batch's own outputs, regenerated
            (folder / name).unlink(missing_ok=True)
        write_validation(check, folder)
        results[task] = check
    return results


def step_designed_paths(dataset, subject, method, out_dir, axes_file=None) -> dict:
    """Table 1 analysis of the circle and rectangle sessions; writes ``designed_paths.json``.
    ``axes_file``: as :func:`step_track`'s."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    results, table = {}, {}
    for task in DESIGNED_TASKS:
        try:
            _, result = _track(dataset, subject, task, method, out_dir, axes_file)
        except ArmtrackError:
            continue
        fs = 1.0 / np.median(np.diff(result.time))
        try:
            analysis = designed_paths.analyse(result.wrist, fs, task)
        except ArmtrackError as exc:
            table[task] = {"error": exc.problem}
            continue
        results[task] = analysis
        table[task] = {**analysis.table, "cycles": analysis.cycles}
    (out_dir / f"designed_paths_{method}.json").write_text(json.dumps(table, indent=2) + "\n")
    return results


# ------------------------------------------------------------------------------- batch

def notebook_parameters(name: str, dataset, subject: str, method: str, folder: Path,
                        axes_task: str | None = None, markers: dict | None = None,
                        labels: dict | None = None) -> dict:
    """The papermill parameters of notebook ``name`` for one subject whose outputs go to
    ``folder``: with ``axes_task`` the tracking notebook calibrates the elbow's axes on that
    task's recording first (``axes_from``) and the notebooks after it track with the file it
    writes (``axes_file``); ``markers``, ``labels`` go to the validation notebook (a lab's
    marker set, :func:`step_validate`)."""
    parameters = {"dataset": str(Path(dataset).resolve()), "subject": subject,
                  "method": method, "out_dir": str(folder.resolve())}
    if axes_task and name == "03_track":
        parameters["axes_from"] = axes_task
    elif axes_task and name in ("04_validate_optical", "05_designed_paths"):
        parameters["axes_file"] = str(axes_file_of(folder.resolve(), subject))
    if name == "04_validate_optical":
        parameters.update({key: value for key, value in (("markers", markers),
                                                         ("labels", labels)) if value})
    return parameters


def _run_subject(subject: str, dataset: str, out: str, method: str, notebooks,
                 source: str, axes_task: str | None = None, markers: dict | None = None,
                 labels: dict | None = None) -> dict:
    """Execute and render one subject's notebooks from ``source``, then compute its rows of
    the other method (:func:`comparison_rows`, under ``"comparison"``) (in a worker
    process)."""
    import papermill
    from nbconvert import HTMLExporter
    from traitlets.config import Config

    # the kernel is local; curve-encrypted sockets where the kernel offers them (no warning
    # about plain TCP), plain ones otherwise
    kernel_config = Config({"KernelManager": {"transport_encryption": "auto"}})

    folder = Path(out) / "subjects" / f"sub-{subject}"
    folder.mkdir(parents=True, exist_ok=True)
    done = []
    try:
        for name in notebooks:
            executed = folder / f"{name}.ipynb"
            papermill.execute_notebook(
                str(Path(source) / f"{name}.ipynb"), str(executed),
                parameters=notebook_parameters(name, dataset, subject, method, folder,
                                               axes_task, markers, labels),
                progress_bar=False, kernel_name="python3", cwd=str(folder),
                config=kernel_config,
                # the notebook is done: stop its kernel at once.  jupyter_client (8.10)
                # interrupts a kernel before any stop; a graceful stop then waits, and the
                # kernel logs an ERROR about the KeyboardInterrupt, while an immediate one
                # kills it first, nearly always (once in the 2026-12-24 Dask study's three
                # batches of 20 subjects: "[IPKernelApp] ERROR | KeyboardInterrupt caught
                # in kernel" on the command's error output, its results complete)
                shutdown_kernel="immediate")
            # a report for readers: no code, and no Out[n] prompts beside the results
            exporter = HTMLExporter(exclude_input=True, exclude_input_prompt=True,
                                    exclude_output_prompt=True)
            body, _ = exporter.from_filename(str(executed))
            (folder / f"{name}.html").write_text(body, encoding="utf-8")
            done.append(name)
        return {"subject": subject, "ok": True, "notebooks": done, "error": None,
                "comparison": comparison_rows(dataset, subject, method, markers, labels)}
    except Exception as exc:  # report it in the index; the other subjects go on
        message = str(exc).strip().splitlines()
        return {"subject": subject, "ok": False, "notebooks": done,
                "error": (message[-1] if message else type(exc).__name__)[:500],
                "detail": traceback.format_exc(limit=3)}


def collect_rows(out: Path, subjects: list[str], method: str) -> pd.DataFrame:
    """Tables 1-5 rows from the files the notebooks wrote."""
    from armtrack.reports.paper_tables import COLUMNS as columns
    from armtrack.reports.paper_tables import OPTICAL_ITEMS

    rows = []
    for subject in subjects:
        folder = out / "subjects" / f"sub-{subject}"
        paths = folder / f"designed_paths_{method}.json"
        if paths.exists():
            for task, values in json.loads(paths.read_text()).items():
                # a path the analysis refused is counted, with why (paper_tables.failures)
                scores = ({c: float("nan") for c in columns} | {"note": values["error"]}
                          if "error" in values else {c: values[c] for c in columns})
                rows.append({"table": 1, "test": task, "location": "wrist", **scores,
                             "subject": subject, "method": method})
        for task, items in OPTICAL_ITEMS.items():
            positions = folder / f"{task}_{method}" / "positions.tsv"
            angles = folder / f"{task}_{method}" / "angles.tsv"
            if not positions.exists():
                continue
            pos = pd.read_csv(positions, sep="\t").set_index("Location")
            pos.index = pos.index.str.lower()
            ang = pd.read_csv(angles, sep="\t").set_index("Quantity") if angles.exists() \
                else pd.DataFrame()
            for number, location in items:
                source = ang if location in ang.index else pos
                if location in source.index:
                    rows.append({"table": number, "test": task, "location": location,
                                 **source.loc[location, columns].to_dict(),
                                 "subject": subject, "method": method})
    return pd.DataFrame(rows)


#: the tracking summary's items the study report tables for each recording
TRACKING_ITEMS = ("segment frames from", "forearm's long axis from",
                  "elbow axes not used because")


def collect_tracking(out: Path, subjects: list[str], method: str) -> pd.DataFrame:
    """How each recording the notebooks tracked was tracked: one row per subject and task
    with :data:`TRACKING_ITEMS` (empty where an item does not apply), from the JSON
    summaries :func:`step_track` wrote."""
    rows = []
    for subject in subjects:
        pattern = track_file(out / "subjects" / f"sub-{subject}", subject, "*", method)
        for path in sorted(pattern.parent.glob(pattern.with_suffix(".json").name)):
            summary = json.loads(path.read_text())
            task = path.name.removeprefix(f"sub-{subject}_task-").split("_")[0]
            rows.append({"subject": subject, "task": task,
                         **{item: summary.get(item, "") for item in TRACKING_ITEMS}})
    return pd.DataFrame(rows, columns=["subject", "task", *TRACKING_ITEMS])


#: the key of the ranges of motion in :func:`step_track`'s JSON summary
RANGES_KEY = "range of motion"
#: the key of the repetitions' (:meth:`armtrack.tracking.repetitions.Repetitions.record`)
REPETITIONS_KEY = "range of motion per repetition"


def collect_ranges(out: Path, subjects: list[str], method: str) -> pd.DataFrame:
    """Each tracked recording's range of motion: one row per subject, task and angle, with
    the least and greatest value and the range (deg), from the JSON summaries
    :func:`step_track` wrote."""
    rows = []
    for subject in subjects:
        pattern = track_file(out / "subjects" / f"sub-{subject}", subject, "*", method)
        for path in sorted(pattern.parent.glob(pattern.with_suffix(".json").name)):
            task = path.name.removeprefix(f"sub-{subject}_task-").split("_")[0]
            summary = json.loads(path.read_text())
            repetitions = summary.get(REPETITIONS_KEY, {})
            for angle, found in summary.get(RANGES_KEY, {}).items():
                each = repetitions.get("RangeOfMotion", {}).get(angle, {})
                rows.append({"subject": subject, "task": task, "angle": angle,
                             "least_deg": found["LeastDeg"],
                             "greatest_deg": found["GreatestDeg"],
                             "range_deg": found["RangeDeg"],
                             "repetitions": repetitions.get("Count", 0),
                             "repetition_range_mean_deg": each.get("MeanRangeDeg"),
                             "repetition_range_sd_deg": each.get("SDRangeDeg")})
    return pd.DataFrame(rows, columns=RANGE_SUMMARY_COLUMNS)


#: columns of ``reports/summary_range_of_motion.tsv`` (:func:`collect_ranges`): the
#: recording's range and its extremes, and the mean and S.D. of its repetitions' ranges
#: (:mod:`armtrack.tracking.repetitions`), deg
RANGE_SUMMARY_COLUMNS = ["subject", "task", "angle", "least_deg", "greatest_deg", "range_deg",
                         "repetitions", "repetition_range_mean_deg",
                         "repetition_range_sd_deg"]


def ranges_for_reader(ranges: pd.DataFrame) -> pd.DataFrame:
    """:func:`collect_ranges` as the study report shows it: one row per subject and task,
    a column per angle holding ``range (least to greatest)`` in deg ("-" where the angle is
    undefined: the shoulder's plane of an arm never raised 20 deg)."""
    from armtrack.tracking.range_of_motion import ANGLE_NAMES

    def cell(row):
        if row.range_deg is None or pd.isna(row.range_deg):
            return "-"
        text = f"{row.range_deg:.1f} ({row.least_deg:.1f} to {row.greatest_deg:.1f})"
        if pd.notna(row.repetition_range_mean_deg):
            spread = ("" if pd.isna(row.repetition_range_sd_deg)
                      else f" ± {row.repetition_range_sd_deg:.1f}")
            text += f"; each {row.repetition_range_mean_deg:.1f}{spread}"
        return text

    shown = ranges.assign(cell=ranges.apply(cell, axis=1))
    table = shown.pivot(index=["subject", "task"], columns="angle", values="cell")
    table = table[[a for a in ANGLE_NAMES if a in table.columns]]
    table.columns = [f"{angle} (deg)" for angle in table.columns]
    counts = shown.groupby(["subject", "task"]).repetitions.first()
    table.insert(0, "repetitions", counts.reindex(table.index).astype(int))
    return table.reset_index()


_STYLE = """<style>
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 70em; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }
th { background: #eee; } td:first-child, td:nth-child(2), td:nth-child(3) { text-align: left; }
tr.paper td { color: #555; font-style: italic; } .fail { color: #b00; }
table.words td, table.words th { text-align: left; }
</style>"""


def collect_cycle_differences(out: Path, subjects: list[str], method: str) -> pd.DataFrame:
    """Every subject's ``cycle_differences.tsv`` of the optical tests, with a subject column."""
    from armtrack.reports.paper_tables import OPTICAL_ITEMS

    frames = []
    for subject in subjects:
        for task in OPTICAL_ITEMS:
            path = out / "subjects" / f"sub-{subject}" / f"{task}_{method}" / \
                "cycle_differences.tsv"
            if path.exists():
                frames.append(pd.read_csv(path, sep="\t").assign(subject=subject))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


_STUDY_SENTENCE = (
    "Agreement over the subjects, from every subject's movement cycles: the bias with its "
    "95 % CI from a mixed model with the subject as a random effect (a CI that contains 0: "
    "no detectable bias), the 95 % limits of agreement for repeated measures (Bland & Altman "
    "2007: where a single cycle of a new subject falls), and Wilcoxon over the subject means. "
    "Positions in m, angles in deg; a 'range' row is each repetition's range of motion by "
    "the IMUs minus the markers' (range_of_motion.tsv of the validation), deg.")


_RANGES_SENTENCE = (
    "Each angle's range of motion over each recording: the arc between the least and "
    "greatest value it reaches (in brackets), deg. The arc holds up better than its ends, "
    "which a strap's tilt moves alike (reports/benchmarks.md, \"Range of motion\"); forearm "
    "rotation is relative to the start pose and is the skin's, about a tenth short of the "
    "bones' turn; the shoulder's plane of elevation and axial rotation only with the arm "
    "raised 20 deg or more. 'each': the mean +- S.D. of the range over the recording's "
    "repetitions, cut on the tracked arm (its *_repetitions.tsv).")


_TRACKING_SENTENCE = (
    "What set each segment's frame: the elbow's axes fitted to the recording where the fit "
    "holds (else the sensors' own axes, rolls, with the check the fit failed), and where the "
    "forearm's long axis came from (assumed along the sensor's x axis, a strap's tilt "
    "offsets elbow flexion by a constant; an axes calibration of the same straps finds it).")


def write_index(out: Path, outcomes: list[dict], method: str, rows: pd.DataFrame,
                study: pd.DataFrame | None = None, axes_task: str | None = None,
                tracking: pd.DataFrame | None = None,
                ranges: pd.DataFrame | None = None) -> Path:
    """``index.html``: a link per subject and notebook, failures, how each recording was
    tracked (``tracking``, :func:`collect_tracking`), the ranges of motion (``ranges``,
    :func:`collect_ranges`) and the study summary (``axes_task``: the task that calibrated
    each subject's elbow axes, if one did)."""
    from armtrack import __version__
    from armtrack.reports.paper_tables import html as tables_html

    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>armtrack report"
             f"</title>{_STYLE}</head><body><h1>armtrack study report</h1>",
             f"<p>Method: <b>{html.escape(method)}</b>, armtrack {html.escape(__version__)}. "
             "Each subject's notebooks were executed with papermill and rendered without "
             "their code.</p>"]
    if axes_task:
        elbow_task, humeral_task = axes_tasks(axes_task)
        upper = (f"; the upper arm's long axis on its <b>{html.escape(humeral_task)}</b> "
                 "recording" if humeral_task else "")
        parts.append(f"<p>Elbow axes: calibrated on each subject's "
                     f"<b>{html.escape(elbow_task)}</b> recording (one visit, the straps "
                     f"untouched) and refined by each session where it shows them{upper}.</p>")
    parts.append("<h2>Subjects</h2><ul>")
    for outcome in sorted(outcomes, key=lambda o: o["subject"]):
        links = ", ".join(f"<a href='subjects/sub-{outcome['subject']}/{n}.html'>{n}</a>"
                          for n in outcome["notebooks"])
        status = "" if outcome["ok"] else (
            f" <span class='fail'>failed: {html.escape(outcome['error'] or '')}</span>")
        parts.append(f"<li>sub-{html.escape(outcome['subject'])}: {links}{status}</li>")
    parts.append("</ul>")
    if tracking is not None and len(tracking):
        parts += ["<h2>How each recording was tracked</h2>",
                  f"<p>{html.escape(_TRACKING_SENTENCE)}</p>",
                  tracking.to_html(index=False, escape=True, classes="words")]
    if ranges is not None and len(ranges):
        parts += ["<h2>Range of motion</h2>", f"<p>{html.escape(_RANGES_SENTENCE)}</p>",
                  ranges_for_reader(ranges).to_html(index=False, escape=True)]
    if study is not None and len(study):
        from armtrack.reports.reader_tables import for_reader

        styled = for_reader(study)  # the TSV's column names are for programs
        parts += ["<h2>Study summary: agreement for repeated measures</h2>",
                  f"<p>{html.escape(_STUDY_SENTENCE)}</p>", styled.to_html()]
    parts.append("<h2>Study summary: the paper's Tables 1-5, for comparison</h2>")
    if len(rows):
        parts.append(tables_html(rows))
    else:
        parts.append("<p class='fail'>No results to summarise.</p>")
    parts.append("</body></html>")
    path = out / "index.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path


def comparison_rows(dataset, subject: str, method: str, markers: dict | None = None,
                    labels: dict | None = None) -> pd.DataFrame:
    """Tables 1-5 rows of the other method for one subject (the paper's pipeline beside
    armtrack, or armtrack beside it), for the study summary: computed in the subject's task,
    so that a cluster spreads them with the notebooks; empty where the subject has no session
    the tables need."""
    from armtrack.reports.paper_tables import reproduce

    other = "zhou2008" if method != "zhou2008" else "armtrack"
    try:
        return quietly(reproduce, dataset, methods=(other,), subjects=[subject],
                       markers=markers, labels=labels)
    except ArmtrackError:  # e.g. no session the tables need
        return pd.DataFrame()


def _subject_task(arguments: tuple) -> dict:
    return _run_subject(*arguments)


def run_batch(dataset: str | Path, out: str | Path, *, subjects: list[str] | None = None,
              method: str = tracking.DEFAULT_METHOD, jobs: int = 1, progress: bool = True,
              notebooks=BATCH_NOTEBOOKS, scheduler: str | None = None,
              cluster=None, axes_task: str | None = None, markers: dict | None = None,
              labels: dict | None = None) -> list[dict]:
    """Execute the notebooks for each subject; write HTML, ``index.html`` and summary TSV.

    One task per subject (its notebooks, then the other method's rows of Tables 1-5 for the
    study summary: :func:`comparison_rows`): in this process (``jobs`` 1), on a local Dask
    cluster of ``jobs`` worker processes (``cluster``: one started beforehand,
    :class:`armtrack.reports.cluster.ClusterStart`), or on the Dask scheduler at
    ``scheduler`` (whose workers must see ``dataset`` and ``out`` at the same paths).
    Returns one outcome per subject (``ok``, ``error``) in the subjects' order; a failing
    subject does not stop the others.

    ``axes_task`` (a dataset recorded as one visit per subject, the straps untouched): each
    subject's elbow axes are calibrated on its recording of that task (the tracking
    notebook's first step, ``sub-XX_axes.json``) and its sessions tracked with them
    (``armtrack`` only); a subject without that recording, or whose calibration is refused,
    fails with the reason.

    ``markers``, ``labels``: how the optical recordings' markers are read, for every
    subject (a lab's marker set: :func:`step_validate`).
    """
    dataset, out = Path(dataset), Path(out)
    check_axes_task(axes_task, method)
    chosen = bids.chosen_subjects(dataset, subjects)
    source = notebook_dir()
    out.mkdir(parents=True, exist_ok=True)
    outcomes = []
    arguments = [(s, str(dataset), str(out), method, notebooks, str(source), axes_task,
                  markers, labels) for s in chosen]
    done = run_tasks(_subject_task, arguments, chosen, jobs=jobs, scheduler=scheduler,
                     progress="subject" if progress else None, cluster=cluster)
    for subject, task in zip(chosen, done, strict=True):
        outcomes.append(task.value if task.ok else {"subject": subject, "ok": False,
                                                    "notebooks": [], "error": task.error})
    rows = collect_rows(out, [o["subject"] for o in outcomes], method)
    # the other method's rows, which each subject's task computed beside its notebooks
    frames = [rows, *(o.pop("comparison") for o in outcomes if o["ok"])]
    frames = [frame for frame in frames if len(frame)]
    rows = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    if len(rows):
        rows.to_csv(out / "summary_tables.tsv", sep="\t", index=False, float_format="%.6g")
        from armtrack.reports.paper_tables import markdown

        (out / "summary_tables.md").write_text(markdown(rows) + "\n")
    from armtrack.validation.agreement import study_agreement

    differences = collect_cycle_differences(out, [o["subject"] for o in outcomes], method)
    study = study_agreement(differences) if len(differences) else pd.DataFrame()
    if len(study):
        study.to_csv(out / "summary_agreement.tsv", sep="\t", index=False, float_format="%.6g")
    tracking = collect_tracking(out, [o["subject"] for o in outcomes], method)
    if len(tracking):
        tracking.to_csv(out / "summary_tracking.tsv", sep="\t", index=False)
    ranges = collect_ranges(out, [o["subject"] for o in outcomes], method)
    if len(ranges):
        ranges.to_csv(out / "summary_range_of_motion.tsv", sep="\t", index=False)
    write_index(out, outcomes, method, rows, study, axes_task, tracking, ranges)
    return outcomes
