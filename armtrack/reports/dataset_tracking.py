"""Track every IMU recording of every subject of a dataset: one task per subject, run
serially or on Dask (:mod:`armtrack.reports.cluster`).

Each subject's recordings are written to ``OUT/sub-XX/<recording>_desc-<method>_track.tsv``
(the columns of ``armtrack track``).  ``zhou2008`` fits the subject's λ on its ``lambdacal``
recording and runs as the paper did (:func:`armtrack.reports.summary.track_for_tables`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from armtrack.core.errors import ArmtrackError
from armtrack.io import bids
from armtrack.io.track_table import track_sidecar_path, write_track_sidecar
from armtrack.io.tsv import write_array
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
    """

    dataset: str
    subject: str
    recordings: tuple
    method: str


def output_name(recording: Path, method: str) -> str:
    """``sub-01_task-reaching_tracksys-imu_desc-armtrack_track.tsv`` for a motion TSV."""
    stem = Path(recording).name.removesuffix("_motion.tsv")
    return f"{stem}_desc-{method}_track.tsv"


def plan(dataset: str | Path, out: str | Path, method: str,
         subjects: list[str] | None = None) -> list[SubjectJob]:
    """The jobs of a batch, refusing it (ArmtrackError) before any work when an output
    exists already or a subject is unknown."""
    # absolute: the workers may run elsewhere (a cluster on a shared filesystem)
    dataset, out = Path(dataset).resolve(), Path(out).resolve()
    participants = bids.read_participants(dataset)
    chosen = list(participants.index) if not subjects else list(subjects)
    unknown = [s for s in chosen if s not in participants.index]
    if unknown:
        raise ArmtrackError(dataset / "participants.tsv", f"no subject(s) {', '.join(unknown)}")
    jobs = []
    for subject in chosen:
        files = bids.find_recordings(dataset, subject=subject, tracking_system="imu")
        pairs = tuple((str(f), str(out / f"sub-{subject}" / output_name(f, method)))
                      for f in files)
        for _, target in pairs:
            for path in (Path(target), track_sidecar_path(target)):
                if path.exists():
                    raise ArmtrackError(path, "exists already; not overwritten (remove it or "
                                        "choose another --out)")
        jobs.append(SubjectJob(str(dataset), subject, pairs, method))
    if not any(job.recordings for job in jobs):
        raise ArmtrackError(dataset, "no IMU recordings (*_tracksys-imu_motion.tsv) found")
    return jobs


def track_subject(job: SubjectJob) -> list[str]:
    """Track and write one subject's recordings; returns the files written."""
    from armtrack.reports.batch import subject_lengths

    lengths = subject_lengths(job.dataset, job.subject)
    lam = (subject_lambda(Path(job.dataset), job.subject, lengths, {})
           if job.method == "zhou2008" else None)
    written = []
    for source, target in job.recordings:
        recording = bids.read_motion(source)
        task = bids.parse_entities(source).get("task")
        result = track_for_tables(recording, lengths, job.method, lam, task)
        Path(target).parent.mkdir(parents=True, exist_ok=True)
        write_array(Path(target), result.to_array(), tracking.TRACK_COLUMNS)
        write_track_sidecar(target, result.info.sidecar())
        written.append(target)
    return written


def track_dataset(dataset: str | Path, out: str | Path, *, method: str = tracking.DEFAULT_METHOD,
                  subjects: list[str] | None = None, jobs: int = 1,
                  scheduler: str | None = None, progress: bool = True,
                  cluster=None) -> list[TaskOutcome]:
    """Track a dataset, one task per subject (see :func:`run_tasks` for ``jobs``,
    ``scheduler`` and ``cluster``); outcomes in the subjects' order, each with the files
    written or its error."""
    planned = plan(dataset, out, method, subjects)
    return run_tasks(track_subject, planned, [job.subject for job in planned], jobs=jobs,
                     scheduler=scheduler, progress="subject" if progress else None,
                     cluster=cluster)
