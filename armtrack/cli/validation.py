"""Validation subcommands of the ``armtrack`` CLI: ``validate``, ``paper-tables``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armtrack.core.errors import ArmtrackError


def _mapping(text: str | None, option: str) -> dict | None:
    """``a=B,c=D`` into a dict; one-line error on malformed input."""
    if not text:
        return None
    out = {}
    for item in text.split(","):
        if "=" not in item:
            raise ArmtrackError(None, f"{option}: expected NAME=LABEL pairs, got {item!r}")
        key, value = (part.strip() for part in item.split("=", 1))
        out[key] = value
    return out


def _marker_options(args) -> tuple[dict | None, dict | None]:
    """The ``--markers`` (joint centre to marker) and ``--labels`` (landmark to marker)
    maps; one-line error on a joint that is not the wrist, elbow or shoulder."""
    direct = _mapping(args.markers, "--markers")
    if direct:
        unknown = set(direct) - {"wrist", "elbow", "shoulder"}
        if unknown:
            raise ArmtrackError(None, f"--markers: unknown joint(s) {', '.join(sorted(unknown))}"
                                " (use wrist, elbow, shoulder)")
    return direct, _mapping(args.labels, "--labels")


def _add_marker_options(parser) -> None:
    """``--markers`` and ``--labels``: how an optical recording's markers are read."""
    parser.add_argument("--markers", metavar="wrist=LABEL,elbow=LABEL,shoulder=LABEL",
                        help="joint centres straight from these markers (no offsets); "
                        "LABEL+LABEL: their midpoint (ISB: elbow=lateral+medial epicondyle, "
                        "wrist=radial+ulnar styloid, in that order: forearm rotation is then "
                        "compared too)")
    parser.add_argument("--labels", metavar="landmark=LABEL,...",
                        help="rename the default landmarks (wrist, epicondyle, acromion, C7, "
                        "forearm_wand, upper_arm_wand, chair_top, chair_bottom, ...)")


def _cmd_validate(args) -> int:
    from armtrack.io.markers import read_markers
    from armtrack.io.track_table import read_track_table
    from armtrack.validation.joint_centres import marker_labels
    from armtrack.validation.validate import validate

    direct, labels = _marker_options(args)
    window = _validation_window(args)
    if window:
        from armtrack.validation.long_validation import validate_in_windows

        result = validate_in_windows(args.tracked, args.reference, direct=direct,
                                     labels=labels, test=args.test,
                                     shoulder_centre=args.shoulder_centre,
                                     max_lag=args.max_lag, side=args.arm, window=window,
                                     progress=not args.quiet)
        return _report_validation(result, args)
    # only the markers the joint centres need are kept of the reference (a long recording
    # of a lab's whole marker set), and handed over, not held here: validate lets them go
    # once it has the joint centres
    result = validate(read_track_table(args.tracked),
                      read_markers(args.reference, marker_labels(labels, direct),
                                   progress=False if args.quiet else None), direct=direct,
                      labels=labels, test=args.test,
                      shoulder_centre=args.shoulder_centre, max_lag=args.max_lag,
                      side=args.arm)
    return _report_validation(result, args)


def _validation_window(args) -> float | None:
    """s of frames per window, or None to validate the whole recordings at once: by
    default, windows for a reference longer than
    ``long_validation.WHOLE_RECORDING_DURATION``."""
    from armtrack.validation import long_validation

    if args.window is not None:
        if args.window < 0 or 0 < args.window < 10:
            raise ArmtrackError(None, f"--window {args.window:g}: give 0 (whole) or at least "
                                "10 s")
        return args.window or None
    from armtrack.io.markers import marker_duration

    duration = marker_duration(args.reference)
    if duration is not None and duration > long_validation.WHOLE_RECORDING_DURATION:
        return long_validation.WINDOW_DURATION
    return None


def _range_lines(agreement) -> list[str]:
    """One line per angle of the agreement's range rows: each repetition's range of motion,
    the IMUs' minus the markers', its bias and limits over the repetitions (deg)."""
    from armtrack.validation.ranges import RANGE_QUANTITY

    if not len(agreement):
        return []
    lines = []
    for row in agreement[agreement.quantity == RANGE_QUANTITY].itertuples():
        limits = (f", limits {row.loa_low:+.2f} to {row.loa_high:+.2f}"
                  if np.isfinite(row.loa_low) else "")
        lines.append(f"range of motion per repetition, IMUs - markers: "
                     f"{row.location.replace('_', ' ')} {row.bias:+.2f} deg{limits} "
                     f"({row.n_cycles} repetitions)")
    return lines


def _report_validation(result, args) -> int:
    from armtrack.reports.validation_files import write_validation

    written = write_validation(result, args.out, figures=not args.no_figures)
    print(result.positions.to_string(index=False, float_format=lambda v: f"{v:.4f}"))
    if len(result.angles):
        print(result.angles.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    for line in _range_lines(result.agreement):
        print(line)
    print(f"lag {result.sync['lag_s']:+.3f} s ({result.sync['signal']}); "
          f"written to {Path(args.out)} ({', '.join(p.name for p in written.values())})")
    return 0


def _cmd_paper_tables(args) -> int:
    from armtrack.reports.paper_tables import write

    out = Path(args.out)
    if out.exists() and not args.overwrite:
        raise ArmtrackError(out, "exists already; not overwritten (use --overwrite)")
    markers, labels = _marker_options(args)
    write(args.data, out, methods=tuple(args.method or ("armtrack", "zhou2008")),
          subjects=args.subject, markers=markers, labels=labels)
    print(f"written: {out}")
    return 0


def _cmd_report(args) -> int:
    from armtrack.reports.batch import run_batch

    if not args.all and not args.subject:
        raise ArmtrackError(None, "report needs --subject ID (repeatable) or --all")
    # --subject with --all: only those subjects, as track --all takes it
    markers, labels = _marker_options(args)
    outcomes = run_batch(args.data, args.out, subjects=args.subject or None,
                         method=args.method, jobs=args.jobs, progress=not args.quiet,
                         scheduler=args.scheduler, cluster=getattr(args, "cluster", None),
                         axes_task=args.axes_from, markers=markers, labels=labels)
    failed = [o for o in outcomes if not o["ok"]]
    for outcome in failed:
        print(f"sub-{outcome['subject']} failed: {outcome['error']}")
    print(f"{len(outcomes) - len(failed)} of {len(outcomes)} subjects reported: "
          f"{Path(args.out) / 'index.html'}")
    return 1 if failed else 0


def add_commands(sub) -> None:
    """Register the validation and report subcommands."""
    rep = sub.add_parser("report", help="execute the notebooks per subject (papermill) and "
                         "write HTML reports with a study summary")
    rep.add_argument("--subject", action="append", help="subject label (repeatable)")
    rep.add_argument("--all", action="store_true", help="every subject in participants.tsv "
                     "(with --subject: only those)")
    rep.add_argument("--data", required=True, metavar="DATASET")
    rep.add_argument("--out", default="reports", metavar="DIR")
    rep.add_argument("--jobs", type=int, default=1,
                     help="worker processes of a local Dask cluster (default 1: serial)")
    rep.add_argument("--scheduler", metavar="ADDRESS",
                     help="run on an existing Dask cluster (tcp://host:port); its workers must "
                     "see --data and --out at the same paths")
    rep.add_argument("--method", default="armtrack", choices=("armtrack", "vqf", "zhou2008"))
    rep.add_argument("--axes-from", metavar="TASK[,HUMERAL_TASK]",
                     help="calibrate each subject's elbow axes on its recording of TASK (e.g. "
                     "rotation), and the upper arm's axis on its HUMERAL_TASK recording where "
                     "given (e.g. humeralrotation), and track its sessions with them: a "
                     "dataset recorded as one visit per subject, the straps untouched "
                     "(armtrack only)")
    _add_marker_options(rep)
    rep.add_argument("--quiet", action="store_true")
    rep.set_defaults(func=_cmd_report)

    val = sub.add_parser("validate", help="compare an armtrack track table with an optical "
                         "reference (C3D, TRC, CODA TSV, BIDS-Motion)")
    val.add_argument("tracked", metavar="TRACKED.tsv")
    val.add_argument("reference", metavar="REFERENCE")
    _add_marker_options(val)
    val.add_argument("--shoulder-centre", choices=("acromion", "functional"),
                     default="acromion")
    val.add_argument("--test", help="name of the test in the tables (default: the task)")
    val.add_argument("--max-lag", type=float, default=3.0, help="clock search window, s")
    val.add_argument("--arm", choices=("right", "left"), help="the arm the markers are on "
                     "(default: what the track table's JSON sidecar says, else right)")
    val.add_argument("--window", type=float, metavar="S",
                     help="validate in windows of S s of frames, in bounded memory, with the "
                     "same tables (default: windows of 300 s for a reference beyond 75 min "
                     "of frames, else whole; 0: whole)")
    val.add_argument("--no-figures", action="store_true")
    val.add_argument("--quiet", action="store_true", help="no progress bar while a long "
                     "optical recording is read")
    val.add_argument("--out", required=True, metavar="DIR")
    val.set_defaults(func=_cmd_validate)

    tab = sub.add_parser("paper-tables", help="reproduce the paper's Tables 1-5 on a dataset")
    tab.add_argument("--data", required=True, metavar="DATASET")
    tab.add_argument("--subject", action="append", help="subject label(s) (default: all)")
    tab.add_argument("--method", action="append", choices=("armtrack", "vqf", "zhou2008"))
    tab.add_argument("--out", default="reports/paper_tables.md")
    tab.add_argument("--overwrite", action="store_true")
    _add_marker_options(tab)
    tab.set_defaults(func=_cmd_paper_tables)
