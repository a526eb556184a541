"""Offline VQF in bounded memory: ``vqf.offlineVQF``'s result, computed a chunk at a time.

``vqf.offlineVQF`` (Laidig & Seel 2023, the package's ``offline_vqf.cpp``) needs the whole
recording in memory.  Its steps are each either VQF's own real-time filter, whose state
carries from one chunk to the next, or a recursion that carries a small state:

1. the real-time VQF forwards (bias estimate and its covariance at every sample);
2. the real-time VQF backwards (reversed samples, negated rates); the two bias estimates
   are averaged through their covariances;
3. the rates, less that bias, integrated from the identity (``quat3D``);
4. the specific force in that frame, low-passed forwards and backwards (VQF's second-order
   Butterworth with ``tauAcc``; the forward pass starts from the mean of its first
   ``tauAcc`` seconds, the backward pass from the steady state of the last sample);
5. the inclination correction: the rotation that takes each low-passed force to vertical,
   accumulated (written here as the running product of the smallest rotations between
   consecutive force directions, the same rotations in another order of evaluation);
6. with a magnetometer, the heading disagreement filtered forwards and backwards with
   ``tauMag``, its gain lowered during magnetic disturbances as VQF lowers it.

Steps 1-2 run in VQF's C++ (the real-time class, batch updates); steps 3-6 are vectorised
here, carrying each recursion's state across chunks, with the chunks of the backward steps
taken from the end.  Intermediate values go to temporary files (about 100 bytes a sample
per sensor), so memory is bounded by the chunk size.  Equal to ``vqf.offlineVQF`` to
rounding (``tests/tracking/test_streamed_vqf.py``), except where a heading disagreement
exceeds 180 deg (the recursion of step 6 is solved in unwrapped angles).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import vqf

from armtrack.core.rotations import quat_cumulative_product, quat_multiply, quat_rotate
from armtrack.core.row_store import RowStore


def lfilter(*args, **kwargs):
    """``scipy.signal.lfilter``, imported on first use: ``scipy.signal`` takes most of a
    second to import, and ``armtrack track`` imports this module even for a recording it
    tracks whole."""
    from scipy.signal import lfilter as scipy_lfilter

    return scipy_lfilter(*args, **kwargs)

#: samples per chunk of every pass (small chunks stay in cache: 8192 rows took half the
#: time of 65536 on 1 h at 100 Hz)
CHUNK_ROWS = 8192
_EPS = np.finfo(float).eps


def _chunks(rows: slice, size: int) -> list[slice]:
    return [slice(a, min(a + size, rows.stop)) for a in range(rows.start, rows.stop, size)]


def _butter_coefficients(tau: float, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """VQF's second-order Butterworth low-pass (``VQF::filterCoeffs``): b (3,), a (3,)."""
    if tau < ts / 2:
        return np.array([1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    cutoff = (np.sqrt(2) / (2.0 * np.pi)) / tau
    c = np.tan(np.pi * cutoff * ts)
    d = c * c + np.sqrt(2) * c + 1
    b0 = c * c / d
    return (np.array([b0, 2 * b0, b0]),
            np.array([1.0, 2 * (c * c - 1) / d, (1 - np.sqrt(2) * c + c * c) / d]))


def _steady_state(x0: np.ndarray, b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Filter state (2, D) at rest at ``x0`` (D,) (``VQF::filterInitialState``)."""
    return np.stack([x0 * (1 - b[0]), x0 * (b[2] - a[2])])


class _ForwardLowpass:
    """VQF's forward low-pass: the running mean for the first ``tau`` s, then the filter."""

    def __init__(self, tau: float, ts: float):
        self.b, self.a = _butter_coefficients(tau, ts)
        self.tau, self.ts = tau, ts
        self.count, self.total, self.state = 0, 0.0, None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        out = np.empty_like(x)
        begin = 0
        if self.state is None:
            counts = self.count + np.arange(1, len(x) + 1)
            done = np.flatnonzero(counts * self.ts >= self.tau)
            begin = int(done[0]) + 1 if len(done) else len(x)
            sums = self.total + np.cumsum(x[:begin], axis=0)
            out[:begin] = sums / counts[:begin, None]
            self.count = int(counts[begin - 1]) if begin else self.count
            self.total = sums[-1] if begin else self.total
            if len(done):
                self.state = _steady_state(out[begin - 1], self.b, self.a)
        if begin < len(x):
            out[begin:], self.state = lfilter(self.b, self.a, x[begin:], axis=0, zi=self.state)
        return out


class _HeadingFilter:
    """VQF's heading-disagreement filter in one direction (``filterDelta`` of
    ``offline_vqf.cpp``), fed chunk by chunk in the direction it runs."""

    def __init__(self, ts: float, params: dict):
        self.ts = ts
        self.tau = params["tauMag"]
        self.gain = 1 - np.exp(-ts / self.tau) if self.tau > 0 else (1.0 if self.tau == 0 else 0.0)
        self.rejection = bool(params["magDistRejectionEnabled"])
        self.max_rejection = params["magMaxRejectionTime"]
        self.factor = params["magRejectionFactor"]
        self.heading = None  # unwrapped
        self.init_gain = 1.0
        self.reject_time = 0.0

    def _gains(self, disturbed: np.ndarray) -> np.ndarray:
        """The gain at each sample once the fast start is over (runs of the rejection
        state machine)."""
        gains = np.full(len(disturbed), self.gain)
        if not self.rejection or not len(disturbed):
            return gains
        edges = np.flatnonzero(np.diff(disturbed.astype(np.int8))) + 1
        bounds = np.concatenate([[0], edges, [len(disturbed)]])
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            # the rejection time as VQF keeps it: one sample period added (subtracted) at
            # a time, each sum rounded in turn (a running sum, not a product: at 125 and
            # 150 Hz the product put the end of a rejection one sample off)
            if disturbed[a]:
                times = np.cumsum(np.concatenate([[self.reject_time],
                                                  np.full(b - a, self.ts)]))
                rejected = int(np.searchsorted(times[:-1] > self.max_rejection, True))
                gains[a:a + rejected] = 0.0
                gains[a + rejected:b] = self.gain / self.factor
                self.reject_time = float(times[rejected])
            else:
                times = np.cumsum(np.concatenate([[self.reject_time],
                                                  np.full(b - a, -self.factor * self.ts)]))
                # once at 0 it stays there (VQF clamps it each sample)
                self.reject_time = float(times[-1]) if times[-1] > 0.0 else 0.0
        return gains

    def __call__(self, delta: np.ndarray, disturbed: np.ndarray) -> np.ndarray:
        out = np.empty_like(delta)
        if self.heading is None:
            self.heading = float(delta[0])
        i = 0
        # the fast start (gain at least 1/n for tauMag s): a short exact loop
        while self.init_gain != 0.0 and i < len(delta):
            k = self.gain
            if self.rejection:
                if disturbed[i]:
                    if self.reject_time <= self.max_rejection:
                        self.reject_time += self.ts
                        k = 0.0
                    else:
                        k /= self.factor
                else:
                    self.reject_time = max(self.reject_time - self.factor * self.ts, 0.0)
            k = max(k, self.init_gain)
            self.init_gain = self.init_gain / (self.init_gain + 1)
            if self.init_gain * self.tau < self.ts:
                self.init_gain = 0.0
            self.heading += k * _wrap(delta[i] - self.heading)
            out[i] = self.heading
            i += 1
        if i < len(delta):
            rest = delta[i:]
            gains = self._gains(disturbed[i:])
            # unwrapped: each disagreement stays within +-180 deg of the filtered heading
            target = np.unwrap(rest)
            target += 2 * np.pi * np.round((self.heading - target[0]) / (2 * np.pi))
            filtered = np.empty_like(target)
            edges = np.flatnonzero(np.diff(gains)) + 1
            bounds = np.concatenate([[0], edges, [len(gains)]])
            for a, b in zip(bounds[:-1], bounds[1:], strict=True):
                k = gains[a]
                if k == 0.0:
                    filtered[a:b] = self.heading
                else:
                    filtered[a:b], _ = lfilter([k], [1.0, -(1.0 - k)], target[a:b],
                                               zi=[(1.0 - k) * self.heading])
                self.heading = float(filtered[b - 1])
            out[i:] = filtered
        return _wrap(out)


def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def _smallest_rotation(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4) of the smallest rotations taking unit vectors ``source`` to
    ``target`` (N, 3)."""
    q = np.concatenate([1.0 + np.sum(source * target, axis=1, keepdims=True),
                        np.cross(source, target)], axis=1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _to_vertical(v: np.ndarray) -> np.ndarray:
    """VQF's inclination correction of one unit vector (3,) (``accCorrection``)."""
    w = np.sqrt((v[2] + 1) / 2)
    if w > 1e-6:
        return np.array([w, 0.5 * v[1] / w, -0.5 * v[0] / w, 0.0])
    return np.array([0.0, 1.0, 0.0, 0.0])


def streamed_offline_vqf(read: Callable[[slice], tuple], rows: slice, fs: float,
                         write: Callable[[int, np.ndarray], None], *,
                         chunk_rows: int = CHUNK_ROWS, directory=None,
                         workspace: Workspace | None = None) -> None:
    """``vqf.offlineVQF`` of one sensor over ``rows``, a chunk at a time.

    Parameters
    ----------
    read : callable
        ``read(rows) -> (gyr, acc, mag)`` for a slice of rows: rad/s, m/s^2 (N, 3) each and
        uT (N, 3) or None (6-D), gap-free.
    rows : slice
        The rows to run over (one gap-free stretch).
    fs : float
        Hz.
    write : callable
        ``write(first_row, quats)`` receives the ``world_from_sensor`` quaternions (M, 4)
        (9-D with a magnetometer, else 6-D), chunk by chunk, in no particular order.
    chunk_rows : int
        Samples per chunk.
    directory : str or Path, optional
        Folder for the temporary files.
    workspace : Workspace, optional
        Temporary files to use (and keep), e.g. across the sensors of a recording: the
        disk pages are then taken once.
    """
    ts = 1.0 / fs
    chunks = _chunks(rows, chunk_rows)
    given = read

    def read(part):
        return tuple(None if x is None else np.ascontiguousarray(x, dtype=float)
                     for x in given(part))

    origin = rows.start
    n = rows.stop - rows.start

    def local(part: slice) -> slice:
        return slice(part.start - origin, part.stop - origin)

    # the backward pass first, kept; the forward pass then fuses and integrates at once
    owned = workspace is None
    workspace = workspace or Workspace(directory)
    backward = workspace.backward
    try:
        filt = vqf.VQF(ts)
        params = filt.params
        has_mag = None
        for part in reversed(chunks):
            gyr, acc, mag = read(part)
            has_mag = mag is not None
            flipped = (np.ascontiguousarray(-gyr[::-1]), np.ascontiguousarray(acc[::-1]))
            out = (filt.updateBatchFullState(*flipped, np.ascontiguousarray(mag[::-1]))
                   if has_mag else filt.updateBatchFullState(*flipped))
            inverse, weighted = _information(out["biasP"][::-1], -out["bias"][::-1])
            backward.write(local(part).start,
                           np.column_stack([weighted, inverse, out["magDistDetected"][::-1]]))
        disturbed = np.zeros(n, dtype=bool)
        filt = vqf.VQF(ts)
        turned = np.array([1.0, 0.0, 0.0, 0.0])
        lowpass = _ForwardLowpass(params["tauAcc"], ts)
        for part in chunks:
            gyr, acc, mag = read(part)
            out = (filt.updateBatchFullState(gyr, acc, mag) if has_mag
                   else filt.updateBatchFullState(gyr, acc))
            inverse1, weighted1 = _information(out["biasP"], out["bias"])
            behind = backward.read(local(part))
            # covariance-weighted mean of both directions' bias estimates
            bias = _solve_symmetric(inverse1 + behind[:, 3:9], weighted1 + behind[:, 0:3])
            disturbed[local(part)] = out["magDistDetected"] & (behind[:, 9] > 0)
            quat3d = _integrated(gyr - bias, ts, turned)
            turned = quat3d[-1]
            workspace.orientation.write(local(part).start, quat3d)
            workspace.force.write(local(part).start, lowpass(quat_rotate(quat3d, acc)))
        _orientation_passes(read, chunks, local, workspace, disturbed, lowpass, ts, params,
                            has_mag, write, origin)
    finally:
        if owned:
            workspace.close()


def stored_offline_vqf(store: RowStore, columns: slice, stretches: list[slice], fs: float,
                       out: RowStore, *, midpoint: bool, magnetometer: bool = True,
                       workspace: Workspace | None = None, done: Callable[[], None] | None = None,
                       gyro_bias: np.ndarray | None = None) -> None:
    """:func:`streamed_offline_vqf` of one sensor kept in a :class:`RowStore`, over each
    gap-free stretch.

    Parameters
    ----------
    store : RowStore
        The recording: the sensor's acc (m/s^2), gyr (rad/s) and, with 9 columns, mag (uT)
        are ``columns`` of it, in that order.
    columns : slice
        The sensor's 6 or 9 columns.
    stretches : list of slice
        Gap-free rows; each is filtered on its own.
    fs : float
        Hz.
    out : RowStore
        Receives the ``world_from_sensor`` quaternions (4 columns) at the same rows.
    midpoint : bool
        Feed mid-step rates (:func:`armtrack.tracking.orientation.midpoint_rates`).
    magnetometer : bool
        False: 6-D even where the sensor has a magnetometer.
    workspace : Workspace, optional
        Temporary files to reuse.
    done : callable, optional
        Called after each stretch (progress).
    gyro_bias : ndarray (3,), optional
        rad/s taken off the rate before anything else
        (:func:`armtrack.tracking.pipeline.start_gyro_biases`).
    """
    from armtrack.tracking.orientation import midpoint_rates

    for stretch in stretches:
        def read(rows, stretch=stretch):
            before = max(stretch.start, rows.start - 1)
            values = store.read(slice(before, rows.stop))[:, columns]
            acc, gyr = values[:, 0:3], values[:, 3:6]
            if gyro_bias is not None:
                gyr = gyr - gyro_bias
            mag = values[:, 6:9] if values.shape[1] == 9 and magnetometer else None
            if midpoint:  # instantaneous rates fed at mid-step, as track() does
                gyr = midpoint_rates(gyr)
            skip = rows.start - before
            return gyr[skip:], acc[skip:], None if mag is None else mag[skip:]
        streamed_offline_vqf(read, stretch, fs, out.write, workspace=workspace)
        if done is not None:
            done()


class Workspace:
    """The temporary files of :func:`streamed_offline_vqf`: the backward pass's bias
    information (10 columns), the orientation (quat3D, later quat6D), the low-passed force
    and the heading correction.  ``directory``: where they go."""

    def __init__(self, directory=None):
        self.backward = RowStore(10, directory)
        self.orientation = RowStore(4, directory)
        self.force = RowStore(3, directory)
        self.heading = RowStore(1, directory)

    def close(self) -> None:
        for store in (self.backward, self.orientation, self.force, self.heading):
            store.close()


def _information(covariance: np.ndarray, bias: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverses (N, 6: xx yy zz xy xz yz) of symmetric 3x3 covariances given as (N, 9), and
    each inverse times its ``bias`` (N, 3)."""
    inverse = _inverse_symmetric(covariance[:, [0, 4, 8, 1, 2, 5]])
    return inverse, _times(inverse, bias)


def _inverse_symmetric(m: np.ndarray) -> np.ndarray:
    """Inverses of symmetric 3x3 matrices in (N, 6) packed form (cofactors)."""
    xx, yy, zz, xy, xz, yz = m.T
    c_xx = yy * zz - yz * yz
    c_xy = xz * yz - xy * zz
    c_xz = xy * yz - xz * yy
    det = xx * c_xx + xy * c_xy + xz * c_xz
    return np.column_stack([c_xx, xx * zz - xz * xz, xx * yy - xy * xy, c_xy, c_xz,
                            xy * xz - xx * yz]) / det[:, None]


def _times(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Packed symmetric matrices (N, 6) times vectors (N, 3)."""
    xx, yy, zz, xy, xz, yz = m.T
    x, y, z = v.T
    return np.column_stack([xx * x + xy * y + xz * z, xy * x + yy * y + yz * z,
                            xz * x + yz * y + zz * z])


def _solve_symmetric(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    return _times(_inverse_symmetric(m), v)


def _integrated(rates: np.ndarray, ts: float, initial: np.ndarray) -> np.ndarray:
    """``initial`` (4,) times the running product of the rotations by ``rates`` (N, 3)
    rad/s over each period (``integrateGyr``)."""
    speed = np.linalg.norm(rates, axis=1)
    moving = speed > _EPS
    half = 0.5 * speed * ts
    steps = np.zeros((len(speed), 4))
    steps[:, 0] = 1.0
    steps[moving, 0] = np.cos(half[moving])
    steps[moving, 1:] = (np.sin(half[moving]) / speed[moving])[:, None] * rates[moving]
    steps[0] = quat_multiply(initial, steps[0])
    return quat_cumulative_product(steps)


def _orientation_passes(read, chunks, local, workspace, disturbed, lowpass, ts, params,
                        has_mag, write, origin):
    """Steps 4 (its backward part) to 6 of the module docstring."""
    b, a = lowpass.b, lowpass.a
    state = None
    for part in reversed(chunks):
        force = workspace.force.read(local(part))[::-1]
        if state is None:
            state = _steady_state(force[0], b, a)
        smoothed, state = lfilter(b, a, force, axis=0, zi=state)
        workspace.force.write(local(part).start, smoothed[::-1])
    correction = previous = None
    heading = _HeadingFilter(ts, params)
    for part in chunks:
        force = workspace.force.read(local(part))
        direction = force / np.linalg.norm(force, axis=1, keepdims=True)
        if previous is None:
            correction = _to_vertical(direction[0])
            steps = np.concatenate([[[1.0, 0.0, 0.0, 0.0]],
                                    _smallest_rotation(direction[1:], direction[:-1])])
        else:
            steps = _smallest_rotation(direction, np.vstack([previous, direction[:-1]]))
        steps[0] = quat_multiply(correction, steps[0])
        corrections = quat_cumulative_product(steps)
        correction, previous = corrections[-1], direction[-1]
        quat6d = quat_multiply(corrections, workspace.orientation.read(local(part)))
        if not has_mag:
            write(origin + local(part).start, quat6d)
            continue
        _, _, mag = read(part)
        field = quat_rotate(quat6d, mag)
        delta = heading(np.arctan2(field[:, 0], field[:, 1]), disturbed[local(part)])
        workspace.orientation.write(local(part).start, quat6d)
        workspace.heading.write(local(part).start, delta[:, None])
    if not has_mag:
        return
    heading = _HeadingFilter(ts, params)
    for part in reversed(chunks):
        delta = heading(workspace.heading.read(local(part))[::-1, 0],
                        disturbed[local(part)][::-1])[::-1]
        c, s = np.cos(delta / 2), np.sin(delta / 2)
        q = workspace.orientation.read(local(part))
        write(origin + local(part).start, np.column_stack([
            c * q[:, 0] - s * q[:, 3], c * q[:, 1] - s * q[:, 2],
            c * q[:, 2] + s * q[:, 1], c * q[:, 3] + s * q[:, 0]]))
