"""Track every IMU recording of every subject of a dataset: one task per subject, run
serially or on Dask (:mod:`armtrack.reports.cluster`).

Each subject's recordings are written to ``OUT/sub-XX/<recording>_desc-<method>_track.tsv``
(the columns of ``armtrack track``).  ``zhou2008`` fits the subject's λ on its ``lambdacal``
recording and runs as the paper did (:func:`armtrack.reports.summary.track_for_tables`).
With ``axes_task`` (a dataset recorded as one visit per subject, the straps untouched) each
subject's elbow axes are calibrated on its recording of that task
(:func:`armtrack.tracking.pipeline.calibrate_axes`, written as ``sub-XX_axes.json``) and
every recording of the subject is tracked with them; a subject whose calibration is refused
fails with the reason, and the others complete.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from armtrack.core.errors import ArmtrackError
from armtrack.io import bids
from armtrack.io.track_table import track_outputs, write_track_repetitions, write_track_sidecar
from armtrack.io.tsv import write_side_by_side
from armtrack.reports.cluster import TaskOutcome, run_tasks
from armtrack.reports.summary import subject_lambda, track_for_tables
from armtrack.tracking import pipeline as tracking


@dataclass(frozen=True)
class SubjectJob:
    """One subject's share of a dataset batch (what a worker receives).

    Attributes
    ----------
    dataset : str
        BIDS-Motion root (a path the worker can read).
    subject : str
        Label without ``sub-``.
    recordings : tuple of (str, str)
        ``(IMU motion TSV, output TSV)`` pairs.
    method : str
        Tracking method.
    axes_task : str or None
        The task whose recording calibrates the subject's elbow axes (None: none).
    axes_file : str or None
        Where that calibration is written.
    repetitions : str
        Whether each recording is cut into repetitions: ``auto``, ``on``, ``off``
        (:func:`armtrack.tracking.repetitions.cut_by_default`).
    """

    dataset: str
    subject: str
    recordings: tuple
    method: str
    axes_task: str | None = None
    axes_file: str | None = None
    repetitions: str = "auto"


def output_name(recording: Path, method: str) -> str:
    """``sub-01_task-reaching_tracksys-imu_desc-armtrack_track.tsv`` for a motion TSV."""
    stem = Path(recording).name.removesuffix("_motion.tsv")
    return f"{stem}_desc-{method}_track.tsv"


def plan(dataset: str | Path, out: str | Path, method: str,
         subjects: list[str] | None = None, axes_task: str | None = None,
         repetitions: str = "auto") -> list[SubjectJob]:
    """The jobs of a batch, refusing it (ArmtrackError) before any work when an output
    exists already, a subject is unknown, or ``axes_task`` is asked of another method than
    ``armtrack``."""
    # absolute: the workers may run elsewhere (a cluster on a shared filesystem)
    from armtrack.reports.batch import axes_file_of, check_axes_task

    dataset, out = Path(dataset).resolve(), Path(out).resolve()
    check_axes_task(axes_task, method)
    chosen = bids.chosen_subjects(dataset, subjects)
    jobs = []
    for subject in chosen:
        files = bids.find_recordings(dataset, subject=subject, tracking_system="imu")
        pairs = tuple((str(f), str(out / f"sub-{subject}" / output_name(f, method)))
                      for f in files)
        axes_file = str(axes_file_of(out / f"sub-{subject}", subject)) if axes_task else None
        outputs = [p for _, t in pairs for p in track_outputs(t)]
        for path in outputs + ([Path(axes_file)] if axes_file else []):
            if path.exists():
                raise ArmtrackError(path, "exists already; not overwritten (remove it or "
                                    "choose another --out)")
        jobs.append(SubjectJob(str(dataset), subject, pairs, method, axes_task, axes_file,
                               repetitions))
    if not any(job.recordings for job in jobs):
        raise ArmtrackError(dataset, "no IMU recordings (*_tracksys-imu_motion.tsv) found")
    return jobs


def track_subject(job: SubjectJob) -> list[str]:
    """Track and write one subject's recordings; returns the track files written (and
    writes the subject's axes calibration first, with ``axes_task``)."""
    from armtrack.reports.batch import subject_lengths

    lengths = subject_lengths(job.dataset, job.subject)
    lam = (subject_lambda(Path(job.dataset), job.subject, lengths, {})
           if job.method == "zhou2008" else None)
    axes = _subject_axes(job)
    written = []
    for source, target in job.recordings:
        recording = bids.read_motion(source)
        task = bids.parse_entities(source).get("task")
        result = track_for_tables(recording, lengths, job.method, lam, task,
                                  axes_calibration=axes)
        Path(target).parent.mkdir(parents=True, exist_ok=True)
        write_side_by_side(Path(target), result.columns_in_order(), tracking.TRACK_COLUMNS)
        cut = result.repetitions(job.repetitions)
        write_track_sidecar(target, result.sidecar(cut))
        write_track_repetitions(target, cut.table())
        written.append(target)
    return written


def _subject_axes(job: SubjectJob):
    """The subject's axes calibration on its ``axes_task`` recording, written to its
    ``axes_file`` (None without ``axes_task``); ArmtrackError where the subject has no such
    recording or the calibration is refused."""
    if not job.axes_task:
        return None
    from armtrack.reports.batch import subject_axes_calibration

    calibration = subject_axes_calibration(job.dataset, job.subject, job.axes_task)
    calibration.save(job.axes_file)
    return calibration


def track_dataset(dataset: str | Path, out: str | Path, *, method: str = tracking.DEFAULT_METHOD,
                  subjects: list[str] | None = None, jobs: int = 1,
                  scheduler: str | None = None, progress: bool = True,
                  cluster=None, axes_task: str | None = None,
                  repetitions: str = "auto") -> list[TaskOutcome]:
    """Track a dataset, one task per subject (see :func:`run_tasks` for ``jobs``,
    ``scheduler`` and ``cluster``; ``axes_task``: the module docstring; ``repetitions``:
    :class:`SubjectJob`'s); outcomes in the subjects' order, each with the files written or
    its error."""
    planned = plan(dataset, out, method, subjects, axes_task, repetitions)
    return run_tasks(track_subject, planned, [job.subject for job in planned], jobs=jobs,
                     scheduler=scheduler, progress="subject" if progress else None,
                     cluster=cluster)
