"""Orientation estimators behind one interface, batch and streaming.

Every estimator returns quaternions ``(w, x, y, z)``, sensor to world, one per input sample,
where the world is ENU (z up, y magnetic north) when a magnetometer is used and otherwise
z up with an arbitrary but fixed heading.

Methods
-------
``strapdown``
    The paper's gyroscope integration (Zhou et al. 2008, eq. 2): ``R[k+1] = R[k](I + S(w) dt)``
    re-orthonormalised, which is a rotation by ``atan(|w| dt)`` about ``w``, with ``w`` the
    rate sampled at ``k``.  Starts from the inclination (and heading, with a magnetometer)
    of the static start window; nothing corrects drift afterwards.
``vqf``
    VQF (Laidig & Seel 2023, PyPI ``vqf``): 9D with magnetic-disturbance rejection when a
    magnetometer is present, 6D otherwise.  Batch runs the offline (forward-backward)
    variant, streaming the causal one.  The rates are fed as the mean of consecutive samples,
    the rate at the middle of each integration step (rows are values at their own instant;
    integrating ``w[k]`` over ``[k-1, k]`` lags by half a sample, 2 deg at 100 deg/s at 25 Hz).
``vqf6d``
    VQF without the magnetometer.
"""

from __future__ import annotations

import numpy as np
import vqf

from armtrack.core.rotations import quat_cumulative_product, quat_from_rotvec, quat_to_rotvec

METHODS = ("strapdown", "vqf", "vqf6d")


def initial_orientation(acc: np.ndarray, mag: np.ndarray | None = None) -> np.ndarray:
    """Sensor-to-world quaternion (4,) from mean specific force and field at rest.

    Parameters
    ----------
    acc : ndarray (3,) or (N, 3)
        Specific force at rest, m/s^2, sensor frame (points up).
    mag : ndarray (3,) or (N, 3), optional
        Magnetic field, uT, sensor frame; sets the heading (ENU).  Without it the sensor's y
        axis (x if y is near vertical) is taken as north.
    """
    from scipy.spatial.transform import Rotation

    from armtrack.core.rotations import from_rotation

    acc = np.atleast_2d(acc).mean(axis=0)
    up = acc / np.linalg.norm(acc)
    if mag is not None:
        east = np.cross(np.atleast_2d(mag).mean(axis=0), up)
    else:
        ref = np.array([0.0, 1.0, 0.0]) if abs(up[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
        east = np.cross(ref - (ref @ up) * up, up)
    east /= np.linalg.norm(east)
    north = np.cross(up, east)
    world_from_sensor = np.vstack([east, north, up])
    return from_rotation(Rotation.from_matrix(world_from_sensor))


def strapdown(gyr: np.ndarray, fs: float, initial: np.ndarray, *,
              rule: str = "paper") -> np.ndarray:
    """Integrate body rates into orientation, vectorised (log-depth quaternion scan).

    Parameters
    ----------
    gyr : ndarray (N, 3)
        Body angular rate, rad/s, row k at time k/fs.
    fs : float
        Hz.
    initial : ndarray (4,)
        Orientation at sample 0 (sensor to world).
    rule : {"paper", "midpoint"}
        ``paper``: step k -> k+1 uses ``w[k]`` and the first-order update re-orthonormalised
        (angle ``atan(|w| dt)``); ``midpoint``: the exact rotation of ``(w[k] + w[k+1]) / 2``.

    Returns
    -------
    ndarray (N, 4)
    """
    gyr = np.asarray(gyr, dtype=float)
    dt = 1.0 / fs
    if rule == "paper":
        rate = gyr[:-1]
        norm = np.linalg.norm(rate, axis=1, keepdims=True)
        angle = np.arctan(norm * dt)
        rotvec = np.where(norm > 0, rate / np.where(norm > 0, norm, 1.0), 0.0) * angle
    elif rule == "midpoint":
        rotvec = 0.5 * (gyr[1:] + gyr[:-1]) * dt
    else:
        raise ValueError(f"unknown strapdown rule {rule!r}")
    steps = np.vstack([np.asarray(initial, dtype=float)[None, :], quat_from_rotvec(rotvec)])
    return quat_cumulative_product(steps)


def rates_from_increments(delta_q: np.ndarray, fs: float) -> np.ndarray:
    """The constant rate (rad/s, (N, 3), sensor frame) that turns the sensor by each of a
    device's orientation increments (Xsens DeltaQ, ``start_from_end`` of the period ending at
    each row, (N, 4) w, x, y, z) over its period of ``1 / fs`` s: one rate per row for a
    filter, timed as the mean over the period (``interval``)."""
    return quat_to_rotvec(delta_q) * fs


def midpoint_rates(gyr: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
    """Rates at the middle of each step: ``(w[k-1] + w[k]) / 2``, shape (N, 3).

    ``previous`` is the sample before ``gyr[0]`` (streaming); without it row 0 is kept.
    """
    gyr = np.asarray(gyr, dtype=float)
    before = np.vstack([gyr[:1] if previous is None else np.asarray(previous)[None, :], gyr[:-1]])
    return 0.5 * (gyr + before)


def _contiguous(x):
    return None if x is None else np.ascontiguousarray(x, dtype=float)


def vqf_orientation(gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray | None, fs: float, *,
                    offline: bool = True, midpoint: bool = True,
                    params: dict | None = None) -> dict:
    """VQF orientation for a whole recording.

    Parameters
    ----------
    gyr, acc : ndarray (N, 3)
        rad/s and m/s^2, sensor frame.
    mag : ndarray (N, 3) or None
        uT; None for 6D.
    fs : float
        Hz.
    offline : bool
        ``vqf.offlineVQF`` (acausal, best for batch) or the causal ``vqf.VQF``.
    midpoint : bool
        Feed mid-step rates (see the module docstring).
    params : dict, optional
        VQF parameters.

    Returns
    -------
    dict
        ``quat`` (N, 4) (9D when ``mag`` is given, else 6D), ``quat6d`` (N, 4),
        ``bias`` (N, 3) rad/s, ``rest`` (N,) bool, ``mag_disturbed`` (N,) bool or None.
    """
    g = midpoint_rates(gyr) if midpoint else np.asarray(gyr, dtype=float)
    g, a, m = _contiguous(g), _contiguous(acc), _contiguous(mag)
    if offline:
        out = vqf.offlineVQF(g, a, m, 1.0 / fs, params or {})
        rest = out["restDetected"]
        disturbed = out.get("magDistDetected")
    else:
        filt = vqf.VQF(1.0 / fs, **(params or {}))
        out = (filt.updateBatchFullState(g, a, m) if m is not None
               else filt.updateBatchFullState(g, a))
        rest = out["restDetected"]
        disturbed = out.get("magDistDetected")
    quat6d = out["quat6D"]
    return {"quat": out["quat9D"] if m is not None else quat6d, "quat6d": quat6d,
            "bias": out["bias"], "rest": np.asarray(rest, dtype=bool),
            "mag_disturbed": None if disturbed is None else np.asarray(disturbed, dtype=bool)}


def _vqf_quat(gyr, acc, mag, fs, midpoint):
    return vqf_orientation(gyr, acc, mag, fs, offline=True, midpoint=midpoint)["quat"]


def vqf_orientations(sensors: list[tuple], fs: float, *, midpoint: bool = True,
                     worker=None) -> list:
    """Offline VQF quaternions (N, 4) for several sensors.

    Parameters
    ----------
    sensors : list of (gyr, acc, mag)
        Arrays (N, 3) in rad/s, m/s^2, uT (mag may be None).
    fs : float
        Hz.
    midpoint : bool
        Feed mid-step rates.
    worker : OrientationWorker, optional
        A second process (:mod:`armtrack.tracking.orientation_worker`) that estimates the
        last sensor while this one estimates the others: the same quaternions, in about
        the time of one sensor on two cores.  Without it, or if it fails, one after the
        other here (VQF's core holds the GIL, so threads would not overlap).
    """
    sent = worker is not None and len(sensors) > 1 and worker.send(*sensors[-1], fs, midpoint)
    here = sensors[:-1] if sent else sensors
    quats = [_vqf_quat(gyr, acc, mag, fs, midpoint) for gyr, acc, mag in here]
    if sent:
        last = worker.receive()
        quats.append(_vqf_quat(*sensors[-1], fs, midpoint) if last is None else last)
    return quats


RATE_TIMINGS = ("instant", "interval")


def estimate_orientation(gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray | None, fs: float,
                         method: str = "vqf", *, static_samples: int | None = None,
                         rate_timing: str = "instant") -> np.ndarray:
    """Batch orientation of one IMU, quaternions (N, 4), sensor to world.

    Parameters
    ----------
    gyr, acc, mag : ndarray (N, 3)
        rad/s, m/s^2, uT (``mag`` may be None).
    fs : float
        Hz.
    method : str
        One of :data:`METHODS`.
    static_samples : int, optional
        Length of the static start window (strapdown's initial state and gyro bias);
        2 s by default.
    rate_timing : {"instant", "interval"}
        ``instant``: row k is the rate at k / fs (an idealised simulator's convention, and the
        simulator's); VQF is fed mid-step rates.  ``interval``: row k is the mean rate over
        the sample period ending at k (sensors with integrating or decimating filters, as
        in BROAD); fed as they are.
    """
    if rate_timing not in RATE_TIMINGS:
        raise ValueError(f"unknown rate timing {rate_timing!r} (known: instant, interval)")
    if method not in METHODS:
        raise ValueError(f"unknown orientation method {method!r} (known: {', '.join(METHODS)})")
    if method == "strapdown":
        n0 = static_samples or max(1, int(2 * fs))
        initial = initial_orientation(acc[:n0], None if mag is None else mag[:n0])
        return strapdown(gyr, fs, initial, rule="paper")
    return vqf_orientation(gyr, acc, None if method == "vqf6d" else mag, fs,
                           midpoint=rate_timing == "instant")["quat"]


class StreamingOrientation:
    """Causal orientation estimate, fed chunk by chunk (bounded latency: none).

    Parameters
    ----------
    fs : float
        Hz.
    method : str
        ``vqf`` (9D if magnetometer chunks are given), ``vqf6d`` or ``strapdown``.

    Notes
    -----
    ``strapdown`` takes its initial orientation from the first chunk, which should hold
    the static start pose.
    """

    def __init__(self, fs: float, method: str = "vqf", params: dict | None = None):
        if method not in METHODS:
            raise ValueError(f"unknown orientation method {method!r}")
        self.fs = fs
        self.method = method
        self._filter = vqf.VQF(1.0 / fs, **(params or {})) if method != "strapdown" else None
        self._previous_gyr = None
        self._quat = None

    def update(self, gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray | None = None) -> np.ndarray:
        """Feed (M, 3) arrays; returns the (M, 4) orientations of these samples."""
        gyr = np.atleast_2d(np.asarray(gyr, dtype=float))
        acc = np.atleast_2d(np.asarray(acc, dtype=float))
        if self.method == "strapdown":
            if self._quat is None:
                self._quat = initial_orientation(acc, mag)
                chunk = strapdown(gyr, self.fs, self._quat, rule="paper")
            else:
                chunk = strapdown(np.vstack([self._previous_gyr, gyr]), self.fs, self._quat,
                                  rule="paper")[1:]
            self._quat = chunk[-1]
            self._previous_gyr = gyr[-1]
            return chunk
        rates = midpoint_rates(gyr, self._previous_gyr)
        self._previous_gyr = gyr[-1]
        use_mag = mag is not None and self.method == "vqf"
        if use_mag:
            out = self._filter.updateBatchFullState(_contiguous(rates), _contiguous(acc),
                                                    _contiguous(np.atleast_2d(mag)))
            return out["quat9D"]
        out = self._filter.updateBatchFullState(_contiguous(rates), _contiguous(acc))
        return out["quat6D"]
