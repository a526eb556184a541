"""Acquisition subcommand of the ``armtrack`` CLI: ``acquire``."""

from __future__ import annotations

from pathlib import Path

from armtrack.core.errors import ArmtrackError


def _cmd_acquire(args) -> int:
    from armtrack.acquire import devices
    from armtrack.acquire.session import acquire

    if args.list:
        ports = devices.list_ports()
        for device, description in ports:
            print(f"{device}\t{description}")
        if not ports:
            print("no serial ports found")
        return 0
    missing = [name for name, value in (("--port", args.port), ("--subject", args.subject),
                                        ("--task", args.task), ("--out", args.out)) if not value]
    if missing:
        raise ArmtrackError(None, f"acquire needs {', '.join(missing)} (or --list)")
    points = args.points.split(",") if args.points else (
        ["upper_arm", "forearm"] if len(args.port) == 2 else [f"imu{i + 1}"
                                                             for i in range(len(args.port))])
    if len(points) != len(args.port):
        raise ArmtrackError(None, f"{len(args.port)} --port but {len(points)} point names")
    status = acquire(args.port, points, protocol=args.protocol, rate=args.rate,
                     subject=args.subject, task=args.task, out=Path(args.out),
                     duration=args.duration, columns=args.columns, units=args.units,
                     baudrate=args.baudrate, progress=not args.quiet, arm=args.arm,
                     upper_arm_length=args.upper_arm_length,
                     forearm_length=args.forearm_length)
    print(f"recording {status}")
    return 0 if status in ("complete", "interrupted") else 1


def add_commands(sub) -> None:
    acq = sub.add_parser("acquire", help="record two (or more) serial IMUs as BIDS-Motion")
    acq.add_argument("--list", action="store_true", help="list serial ports and exit")
    acq.add_argument("--port", action="append", metavar="PORT",
                     help="serial port, once per sensor (upper arm first); a pyserial URL "
                     "such as socket://127.0.0.1:PORT also (a virtual device on Windows)")
    acq.add_argument("--points", help="tracked point names, comma separated "
                     "(default upper_arm,forearm)")
    acq.add_argument("--protocol", choices=("xbus", "lines"), default="xbus")
    acq.add_argument("--rate", type=float, default=25.0, help="Hz (default 25)")
    acq.add_argument("--subject")
    acq.add_argument("--task")
    acq.add_argument("--arm", choices=("right", "left"), help="the arm the sensors are on "
                     "(written to the sidecar as TrackedArm; else participants.tsv names it)")
    acq.add_argument("--out", metavar="DATASET")
    acq.add_argument("--upper-arm-length", type=float, metavar="M", help="the subject's "
                     "shoulder-to-elbow length, m, added to participants.tsv")
    acq.add_argument("--forearm-length", type=float, metavar="M", help="elbow to wrist "
                     "centre, m, added to participants.tsv")
    acq.add_argument("--duration", type=float, metavar="S", help="stop after S s")
    acq.add_argument("--columns", help="lines protocol: value names, e.g. t,ax,ay,az,gx,gy,gz")
    acq.add_argument("--units", help="lines protocol: e.g. acc=g,gyr=deg/s,mag=uT,t=ms")
    acq.add_argument("--baudrate", type=int, default=115200)
    acq.add_argument("--quiet", action="store_true")
    acq.set_defaults(func=_cmd_acquire)
