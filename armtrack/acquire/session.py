"""One recording session: open the serial ports, start the devices, record to BIDS-Motion."""

from __future__ import annotations

from armtrack.core.errors import ArmtrackError


def acquire(ports, points, *, protocol, rate, subject, task, out, duration=None,
            columns=None, units=None, baudrate=115200, progress=True,
            arm: str | None = None, upper_arm_length: float | None = None,
            forearm_length: float | None = None) -> str:
    """Open the ports, configure Xbus devices, record until done; returns the status.

    Parameters
    ----------
    ports : list of str
        Serial ports, one per sensor (``/dev/ttyUSB0``, ``COM3``...), or pyserial URLs
        (``socket://127.0.0.1:PORT``: a virtual device without pseudo-terminals).
    points : list of str
        Tracked point names in the same order (``upper_arm``, ``forearm``).
    protocol : {"xbus", "lines"}
        Xsens MTi/MTw binary protocol, or text lines from a microcontroller IMU.
    rate : float
        Hz.
    subject, task : str
        BIDS entities of the recording.
    arm : {"right", "left"}, optional
        The arm the sensors are on, written to the sidecar (``TrackedArm``).
    out : Path
        Dataset root; an existing recording there is never overwritten.
    duration : float, optional
        s; until interrupted otherwise.
    columns, units : str, optional
        ``lines`` protocol: value names and units (see ``armtrack acquire --help``).
    upper_arm_length, forearm_length : float, optional
        m, the subject's tape-measured lengths, added to the dataset's ``participants.tsv``
        once the recording is made (checked before it starts: a different value already
        there is refused, :func:`armtrack.io.bids.participant_update`).

    Returns
    -------
    str
        The recording status written to the sidecar (``complete``, ``interrupted``...).
    """
    import serial

    from armtrack.acquire.devices import (
        DeviceThread,
        LineFormat,
        LineStream,
        XbusDevice,
        XbusStream,
    )
    from armtrack.acquire.recorder import Recorder, record
    from armtrack.io import bids
    from armtrack.io.xbus import XbusError

    lengths = {"upper_arm_length": upper_arm_length, "forearm_length": forearm_length}
    bids.participant_update(out, subject, **lengths)  # refused before, not after, recording
    recorder = Recorder(out, subject, task, rate, points,
                        mag_unit="a.u." if protocol == "xbus" else "uT",
                        increments=protocol == "xbus", arm=arm)
    opened = []
    try:
        for port_name in ports:
            try:
                # a port's name or a pyserial URL (socket://HOST:PORT: a virtual device
                # where the platform has no pseudo-terminals)
                opened.append(serial.serial_for_url(port_name, baudrate=baudrate,
                                                    timeout=0.05))
            except (serial.SerialException, OSError, ValueError) as exc:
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
            stream = XbusStream(rate=rate) if protocol == "xbus" else LineStream(
                LineFormat.parse(columns or "t,ax,ay,az,gx,gy,gz,mx,my,mz", ",", units))
            threads.append(DeviceThread(point, port, stream, handles[point]))
        status = record(recorder, threads, duration=duration, progress=progress)
        bids.record_participant(out, subject, **lengths)
        return status
    finally:
        for port in opened:
            port.close()
