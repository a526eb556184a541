"""The ``armtrack`` command line.  Input problems print one line and exit with status 2."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from armtrack.core import garbage
from armtrack.core.blas_threads import single_threaded_blas
from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.core.memory import own_process_memory

EXIT_INPUT_ERROR = 2


def _positive(value: str) -> float:
    number = float(value)
    if not number > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {value}")
    return number


def _cmd_simulate(args) -> int:
    from armtrack.simulate import ArmGeometry, make_demo, simulate_task
    from armtrack.simulate.realism import Realism
    from armtrack.simulate.tasks import EXTRA_TASKS, TASKS

    if args.demo:
        root = Path(args.demo)
        if (root / "participants.tsv").exists() and not args.overwrite:
            raise ArmtrackError(root, "demo dataset exists already; not overwritten "
                                "(use --overwrite to regenerate)")
        profile = args.profile or "realistic"
        make_demo(root, fs=args.fs, overwrite=args.overwrite, progress=not args.quiet,
                  profile=profile)
        print(f"demo dataset ({profile} profile) written to {root}")
        return 0
    if args.from_markers:
        return _simulate_from_markers(args)
    if not args.task or not args.out:
        raise ArmtrackError(None, "simulate needs --demo DIR, or --task and --out, or "
                            "--from-markers FILE and --out")
    if args.task not in TASKS + EXTRA_TASKS:
        raise ArmtrackError(None, f"unknown task {args.task!r} "
                            f"(known: {', '.join(TASKS + EXTRA_TASKS)})")
    geometry = ArmGeometry(upper_arm_length=args.upper_arm_length,
                           forearm_length=args.forearm_length)
    try:
        session = simulate_task(args.task, geometry, fs=args.fs, noise=args.noise,
                                seed=args.seed, duration=args.duration,
                                optical=not args.no_optical,
                                realism=Realism.profile(args.profile or "ideal"), side=args.arm)
    except ValueError as exc:  # impossible geometry or duration for the task
        raise ArmtrackError(None, f"cannot simulate {args.task}: {exc}") from None
    return _write_simulated(args, session, "armtrack simulation", "armtrack simulate")


def _write_simulated(args, session, name: str, generated_by: str) -> int:
    """Write a simulated session into ``args.out``: its files, the subject's segment lengths
    in participants.tsv, the dataset description if there is none; print what was written."""
    import pandas as pd

    from armtrack.io import bids
    from armtrack.simulate import write_session

    written = write_session(args.out, args.subject, session, overwrite=args.overwrite)
    participants_file = Path(args.out) / "participants.tsv"
    table = (bids.read_participants(args.out) if participants_file.exists()
             else pd.DataFrame(columns=["upper_arm_length", "forearm_length"]))
    lengths = session.info["measured_lengths_m"]  # tape measures in the realistic profile
    table.loc[args.subject, ["upper_arm_length", "forearm_length"]] = [
        lengths["upper_arm_length"], lengths["forearm_length"]]
    table.loc[args.subject, "arm"] = session.info.get("side", "right")
    bids.write_participants(args.out, table)
    if not (Path(args.out) / "dataset_description.json").exists():
        bids.write_dataset_description(args.out, name, generated_by)
    for kind, path in written.items():
        print(f"{kind}: {path}")
    return 0


def _label_map(text: str | None) -> dict:
    if not text:
        return {}
    pairs = [item.split("=", 1) for item in text.split(",") if item.strip()]
    if any(len(p) != 2 or not p[0].strip() or not p[1].strip() for p in pairs):
        raise ArmtrackError(None, f"--labels must be landmark=LABEL,..., got {text!r}")
    return {k.strip(): v.strip() for k, v in pairs}


def _simulate_from_markers(args) -> int:
    from armtrack.io.markers import read_markers
    from armtrack.simulate.from_markers import simulate_from_markers

    if not args.out:
        raise ArmtrackError(None, "--from-markers needs --out DATASET")
    table = read_markers(args.from_markers)
    try:
        session = simulate_from_markers(table, side=args.arm, up=args.up,
                                        labels=_label_map(args.labels), fs=args.fs,
                                        noise=args.noise, seed=args.seed)
    except ValueError as exc:
        raise ArmtrackError(args.from_markers, str(exc)) from None
    return _write_simulated(args, session, "armtrack simulation from markers",
                            "armtrack simulate --from-markers")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``armtrack`` (subcommands)."""
    from armtrack import __version__

    parser = argparse.ArgumentParser(prog="armtrack", description=__doc__)
    # the version a result was produced with, for a methods section or a reviewer
    parser.add_argument("--version", action="version", version=f"armtrack {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    sim = sub.add_parser("simulate", help="simulate recordings (or the demo dataset)")
    sim.add_argument("--demo", metavar="DIR", help="write the 4-subject demo dataset to DIR")
    sim.add_argument("--profile", choices=("ideal", "realistic"),
                     help="realistic: people and sensors as they are (strap tilt, relaxed "
                     "start, soft tissue, tape-measured lengths, drift, field gradient, "
                     "period-mean samples, ...); ideal: none of it (default: realistic for "
                     "--demo, ideal for one --task)")
    sim.add_argument("--task", help="task to simulate")
    sim.add_argument("--from-markers", metavar="FILE", help="synthesise the two IMUs from an "
                     "arm's optical markers (C3D, TRC, CODA TSV; task 'markers'): "
                     "acromion, epicondyles and styloids give the segments and the truth")
    sim.add_argument("--arm", choices=("right", "left"), default="right",
                     help="the arm simulated (default right); a left arm is the mirror "
                     "image of the right, or, with --from-markers, built from that arm's "
                     "markers (default labels ...L)")
    sim.add_argument("--up", default="z", help="with --from-markers: the lab's vertical axis "
                     "(x, y, z, -x, ...; default z)")
    sim.add_argument("--labels", metavar="landmark=LABEL,...", help="with --from-markers: "
                     "marker labels of acromion, lateral_epicondyle, medial_epicondyle, "
                     "radial_styloid, ulnar_styloid (default AcromionR, ... or AcromionL, ... with "
                     "--arm left)")
    sim.add_argument("--subject", default="01", help="subject label (default 01)")
    sim.add_argument("--out", metavar="DATASET", help="BIDS-Motion dataset folder")
    sim.add_argument("--fs", type=_positive, default=25.0, help="IMU rate, Hz (default 25)")
    sim.add_argument("--noise", type=float, default=1.0, help="sensor error scale (default 1)")
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--duration", type=_positive, help="s (default: the task's)")
    sim.add_argument("--upper-arm-length", type=_positive, default=0.30, help="m")
    sim.add_argument("--forearm-length", type=_positive, default=0.26, help="m")
    sim.add_argument("--no-optical", action="store_true", help="no optical reference")
    sim.add_argument("--overwrite", action="store_true", help="replace existing files")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.set_defaults(func=_cmd_simulate)

    from armtrack.cli import acquire as cli_acquire
    from armtrack.cli import tracking as cli_tracking
    from armtrack.cli import validation as cli_validation

    cli_tracking.add_commands(sub)
    cli_validation.add_commands(sub)
    cli_acquire.add_commands(sub)
    return parser


def _format_warning(message, category, filename, lineno, line=None):
    return f"armtrack: warning: {message}\n"


def _early_orientation_worker(argv: list[str]):
    """For ``armtrack track`` of one recording with VQF, the second process that estimates
    one sensor's orientation (:mod:`armtrack.tracking.orientation_worker`), started before
    the command imports the rest of the package, so that it is ready when the arrays are."""
    if argv[:1] != ["track"] or {"--all", "--data", "-h", "--help", "zhou2008"} & set(argv):
        return None
    from armtrack.tracking.orientation_worker import OrientationWorker

    return OrientationWorker.if_worthwhile()


#: the modules of the batch commands' tasks (``track --all``, ``report --all``), which the
#: worker processes of an early cluster import as they start; named here, so that the
#: command line need not import them first
BATCH_TASK_MODULES = {"track": "armtrack.reports.dataset_tracking",
                      "report": "armtrack.reports.batch"}


def _early_cluster(argv: list[str]):
    """For ``track --all`` and ``report --all`` with ``--jobs N`` (N > 1), the local Dask
    cluster, started before the command imports the rest of the package and plans the batch
    (:class:`armtrack.reports.cluster.ClusterStart`)."""
    if argv[:1] not in (["track"], ["report"]) or "--all" not in argv \
            or {"--scheduler", "-h", "--help"} & set(argv):
        return None
    jobs = None
    for index, item in enumerate(argv):
        if item == "--jobs" and index + 1 < len(argv):
            jobs = argv[index + 1]
        elif item.startswith("--jobs="):
            jobs = item.split("=", 1)[1]
    try:
        jobs = int(jobs)
    except (TypeError, ValueError):
        return None  # none asked for, or the parser will say what is wrong
    if jobs < 2:
        return None
    from armtrack.reports.cluster import ClusterStart

    return ClusterStart(jobs, BATCH_TASK_MODULES[argv[0]])


def main(argv: list[str] | None = None, *, own_process: bool = False) -> int:
    """Entry point; returns the exit status (0 ok, 2 bad input, 1 failure).

    ``own_process``: the process is the command's alone (the ``armtrack`` program,
    :func:`run`), so the package's imports are kept out of the garbage collector's passes
    (:mod:`armtrack.core.garbage`).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    single_threaded_blas()  # before anything imports numpy
    worker = _early_orientation_worker(argv)
    cluster = _early_cluster(argv)
    try:
        parser = build_parser()  # imports the package
        if own_process:
            garbage.exempt_imports()
        args = parser.parse_args(argv)
        args.orientation_worker, args.cluster = worker, cluster
        own_process_memory()
        warnings.formatwarning = _format_warning
        warnings.simplefilter("always", ArmtrackWarning)
        try:
            return int(args.func(args) or 0)
        except ArmtrackError as exc:
            print(f"armtrack: error: {exc}", file=sys.stderr)
            return EXIT_INPUT_ERROR
        except KeyboardInterrupt:
            print("armtrack: interrupted", file=sys.stderr)
            return 130
    finally:
        if worker is not None:
            worker.close()
        if cluster is not None:  # closed already where the batch used it
            cluster.close()


def run() -> None:
    """The ``armtrack`` program: :func:`main` in a process of its own, exiting with its
    status."""
    garbage.pause_while_importing()
    try:
        status = main(own_process=True)
    except KeyboardInterrupt:  # before the command began (its imports) or as it ended
        print("armtrack: interrupted", file=sys.stderr)
        status = 130
    sys.exit(status)


if __name__ == "__main__":  # pragma: no cover
    run()
