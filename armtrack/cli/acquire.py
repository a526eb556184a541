"""Acquisition subcommand of the ``armtrack`` CLI: ``acquire``."""

from __future__ import annotations

from pathlib import Path

from armtrack.core.errors import ArmtrackError


def _cmd_acquire(args) -> int:
    from armtrack.acquire import devices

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
                     baudrate=args.baudrate, progress=not args.quiet)
    print(f"recording {status}")
    return 0 if status in ("complete", "interrupted") else 1


def acquire(ports, points, *, protocol, rate, subject, task, out, duration=None,
            columns=None, units=None, baudrate=115200, progress=True) -> str:
    """Open the ports, configure Xbus devices, record until done; returns the status."""
    import serial

    from armtrack.acquire.devices import (
        DeviceThread,
        LineFormat,
        LineStream,
        XbusDevice,
        XbusStream,
    )
    from armtrack.acquire.recorder import Recorder, record
    from armtrack.io.xbus import XbusError

    recorder = Recorder(out, subject, task, rate, points,
                        mag_unit="a.u." if protocol == "xbus" else "uT")
    opened = []
    try:
        for port_name in ports:
            try:
                opened.append(serial.Serial(port_name, baudrate=baudrate, timeout=0.05))
            except (serial.SerialException, OSError) as exc:
                raise ArmtrackError(port_name, f"cannot open serial port ({exc})") from None
        if protocol == "xbus":
            for port_name, port in zip(ports, opened, strict=True):
                device = XbusDevice(port)
                try:
                    device.go_to_config()
                    device.set_output_configuration(int(rate))
                    device.go_to_measurement()
                except XbusError as exc:
                    raise ArmtrackError(port_name, str(exc)) from None
        handles = recorder.open()
        threads = []
        for point, port in zip(points, opened, strict=True):
            stream = XbusStream() if protocol == "xbus" else LineStream(
                LineFormat.parse(columns or "t,ax,ay,az,gx,gy,gz,mx,my,mz", ",", units))
            threads.append(DeviceThread(point, port, stream, handles[point]))
        return record(recorder, threads, duration=duration, progress=progress)
    finally:
        for port in opened:
            port.close()


def add_commands(sub) -> None:
    acq = sub.add_parser("acquire", help="record two (or more) serial IMUs as BIDS-Motion")
    acq.add_argument("--list", action="store_true", help="list serial ports and exit")
    acq.add_argument("--port", action="append", metavar="PORT",
                     help="serial port, once per sensor (upper arm first)")
    acq.add_argument("--points", help="tracked point names, comma separated "
                     "(default upper_arm,forearm)")
    acq.add_argument("--protocol", choices=("xbus", "lines"), default="xbus")
    acq.add_argument("--rate", type=float, default=25.0, help="Hz (default 25)")
    acq.add_argument("--subject")
    acq.add_argument("--task")
    acq.add_argument("--out", metavar="DATASET")
    acq.add_argument("--duration", type=float, metavar="S", help="stop after S s")
    acq.add_argument("--columns", help="lines protocol: value names, e.g. t,ax,ay,az,gx,gy,gz")
    acq.add_argument("--units", help="lines protocol: e.g. acc=g,gyr=deg/s,mag=uT,t=ms")
    acq.add_argument("--baudrate", type=int, default=115200)
    acq.add_argument("--quiet", action="store_true")
    acq.set_defaults(func=_cmd_acquire)
