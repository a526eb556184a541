"""Simulated tasks: pose trajectories on the internal grid, each starting with the static pose.

Every task begins with ``START_STILL`` s of the start pose (arm hanging straight down,
forearm neutral, all pose parameters zero) and ends with the arm still.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armtrack.core.rotations import elementary_rotation

from .arm import CARRYING_AXIS_SHARE, POSE_CHANNELS, START_POSE, ArmGeometry
from .profiles import INTERNAL_RATE, Trajectory, keyframes, minimum_jerk, smooth_window

START_STILL = 2.0  # s
END_STILL = 1.0  # s
DESK_HEIGHT = 0.75  # m above the floor
WRIST_ABOVE_DESK = 0.03  # m, wrist centre above the paper
CIRCLE_RADIUS = 0.10  # m
RECTANGLE_SIZE = (0.20, 0.14)  # m, lateral x anterior
TASKS = ("reaching", "shrugging", "rotation", "circle", "rectangle", "lambdacal")
#: tasks the simulator knows besides the demo's: a long session of intermittent movement
#: and the shoulder's internal/external rotation test (a calibration of the upper arm's axis)
EXTRA_TASKS = ("intermittent", "humeralrotation")
DEFAULT_DURATION = {"reaching": 20.0, "shrugging": 20.0, "rotation": 20.0,
                    "circle": 120.0, "rectangle": 120.0, "lambdacal": 50.0,
                    "intermittent": 600.0, "humeralrotation": 20.0}

_deg = np.deg2rad


def _grid(duration: float) -> np.ndarray:
    return np.arange(int(round(duration * INTERNAL_RATE)) + 1) / INTERNAL_RATE


def _pose(t: np.ndarray, **channels) -> np.ndarray:
    pose = np.zeros((len(t), len(POSE_CHANNELS)))
    for name, values in channels.items():
        pose[:, POSE_CHANNELS.index(name)] = values
    return pose


def _repetitions(rng, start: float, stop: float, period: float, jitter: float = 0.1):
    """Start times of repetitions of about ``period`` s that fit in [start, stop]."""
    times, t = [], start
    while True:
        length = period * (1.0 + jitter * rng.uniform(-1, 1))
        if t + length > stop:
            return times
        times.append((t, length))
        t += length


def reaching(geometry: ArmGeometry, rng: np.random.Generator,
             duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Reaching forward with the shoulder still; elbow flexion between ~10 and ~100 deg.

    Returns
    -------
    t : ndarray (M,)
        s, on the internal grid.
    pose : ndarray (M, 8)
        Pose channels (:data:`~armtrack.simulate.arm.POSE_CHANNELS`), rad and m.
    """
    t = _grid(duration)
    keys_t, elev, flex, axial = [0.0, START_STILL], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]
    ready = START_STILL + 1.5
    keys_t.append(ready)
    elev.append(_deg(20))
    flex.append(_deg(100))
    axial.append(_deg(10))
    stop = duration - END_STILL - 1.5
    for t0, length in _repetitions(rng, ready + 0.2, stop - 0.2, 3.0):
        keys_t += [t0 + 0.45 * length, t0 + 0.55 * length, t0 + length]
        elev += [_deg(rng.uniform(50, 65)), None, _deg(20)]
        flex += [_deg(rng.uniform(8, 15)), None, _deg(100)]
        axial += [_deg(rng.uniform(0, 10)), None, _deg(10)]
        for series in (elev, flex, axial):  # hold at the target
            series[-2] = series[-3]
    keys_t += [stop, duration - END_STILL]
    for series in (elev, flex, axial):
        series += [series[-1], 0.0]
    plane = _deg(75.0)
    return t, _pose(t, plane=np.full_like(t, plane), elevation=keyframes(t, keys_t, elev),
                    flexion=keyframes(t, keys_t, flex), axial=keyframes(t, keys_t, axial))


def shrugging(geometry: ArmGeometry, rng: np.random.Generator,
              duration: float, continuous: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Shoulder shrugs of ~8 cm with the arm hanging straight, pausing at top and bottom
    (``continuous``: one shrug after the other, a smooth oscillation of about 0.5 Hz with
    no pause)."""
    t = _grid(duration)
    if continuous:
        window = smooth_window(t, START_STILL + 0.5, duration - END_STILL, 1.0)
        period = rng.uniform(1.8, 2.4)
        phase = 2 * np.pi * (t - START_STILL - 0.5) / period
        wave = 0.5 * (1.0 - np.cos(phase)) * window
        height, fwd = rng.uniform(0.07, 0.09), rng.uniform(-0.01, 0.01)
        flexion = _deg(5.0) * smooth_window(t, START_STILL, duration - END_STILL, 0.8)
        return t, _pose(t, plane=np.full_like(t, _deg(30)),
                        elevation=_deg(rng.uniform(2, 5)) * wave, flexion=flexion,
                        shoulder_z=height * wave, shoulder_y=fwd * wave)
    keys_t, lift, forward, elev = [0.0, START_STILL + 0.5], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]
    # up, hold, down, a short rest: a person shrugging pauses at both ends
    for t0, length in _repetitions(rng, START_STILL + 0.5, duration - END_STILL, 2.5):
        height = rng.uniform(0.07, 0.09)
        keys_t += [t0 + 0.35 * length, t0 + 0.5 * length, t0 + 0.85 * length, t0 + length]
        lift += [height, height, 0.0, 0.0]
        fwd = rng.uniform(-0.01, 0.01)
        forward += [fwd, fwd, 0.0, 0.0]
        e = _deg(rng.uniform(2, 5))
        elev += [e, e, 0.0, 0.0]
    keys_t.append(duration - END_STILL)
    for series in (lift, forward, elev):
        series.append(0.0)
    flexion = _deg(5.0) * smooth_window(t, START_STILL, duration - END_STILL, 0.8)
    return t, _pose(t, plane=np.full_like(t, _deg(30)), elevation=keyframes(t, keys_t, elev),
                    flexion=flexion, shoulder_z=keyframes(t, keys_t, lift),
                    shoulder_y=keyframes(t, keys_t, forward))


def _swung_with_elbow_at_90(rng: np.random.Generator, duration: float, channel: str,
                            frequencies: tuple, amplitudes_deg: tuple
                            ) -> tuple[np.ndarray, np.ndarray]:
    """The upper arm raised 10 deg in a plane 80 deg anterior, the elbow at 90 deg, and one
    pose ``channel`` swung as a sine between ramps from and back to the start pose (its
    frequency, Hz, and amplitude, deg, drawn from the given ranges)."""
    t = _grid(duration)
    up, down = START_STILL + 1.5, duration - END_STILL - 1.5
    keys_t = [0.0, START_STILL, up, down, duration - END_STILL]
    flexion = keyframes(t, keys_t, [0.0, 0.0, _deg(90), _deg(90), 0.0])
    elevation = keyframes(t, keys_t, [0.0, 0.0, _deg(10), _deg(10), 0.0])
    frequency = rng.uniform(*frequencies)
    amplitude = _deg(rng.uniform(*amplitudes_deg))
    swing = amplitude * np.sin(2 * np.pi * frequency * (t - up)) * smooth_window(
        t, up, down, 1.0)
    return t, _pose(t, plane=np.full_like(t, _deg(80)), elevation=elevation, flexion=flexion,
                    **{channel: swing})


def rotation(geometry: ArmGeometry, rng: np.random.Generator,
             duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Forearm pronation/supination of about +-70 deg with the elbow at 90 deg."""
    return _swung_with_elbow_at_90(rng, duration, "pronation", (0.35, 0.45), (65, 75))


def humeral_rotation(geometry: ArmGeometry, rng: np.random.Generator,
                     duration: float, abduction_coupling: float = 0.0,
                     abduction_lag: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The shoulder's internal/external rotation test: the upper arm at the side, the elbow
    at 90 deg, the forearm swung in and out by turning the humerus about its own axis
    (about +-35 deg, as in a range-of-motion test of a patient's shoulder).

    ``abduction_coupling``: the upper arm also abducts by this fraction of the axial
    rotation (a subject whose elbow leaves the trunk as the forearm swings out),
    ``abduction_lag`` s behind it."""
    t, pose = _swung_with_elbow_at_90(rng, duration, "axial", (0.3, 0.4), (30, 40))
    if abduction_coupling:
        elevation, plane, axial = (POSE_CHANNELS.index(c) for c in ("elevation", "plane",
                                                                    "axial"))
        behind = np.interp(t - abduction_lag, t, pose[:, axial])
        lateral = pose[:, elevation] * np.cos(pose[:, plane]) + abduction_coupling * behind
        anterior = pose[:, elevation] * np.sin(pose[:, plane])
        pose[:, elevation] = np.hypot(lateral, anterior)
        pose[:, plane] = np.where(pose[:, elevation] > 1e-9, np.arctan2(anterior, lateral),
                                  pose[:, plane])
    return t, pose


def lambdacal(geometry: ArmGeometry, rng: np.random.Generator,
              duration: float) -> tuple[np.ndarray, np.ndarray]:
    """About 20 repetitions of combined shoulder and elbow flexion, shoulder held still."""
    t = _grid(duration)
    keys_t, elev, flex = [0.0, START_STILL], [0.0, 0.0], [0.0, 0.0]
    for t0, length in _repetitions(rng, START_STILL, duration - END_STILL, 2.3):
        keys_t += [t0 + 0.5 * length, t0 + length]
        elev += [_deg(rng.uniform(40, 70)), 0.0]
        flex += [_deg(rng.uniform(60, 100)), 0.0]
    keys_t.append(duration - END_STILL)
    elev.append(0.0)
    flex.append(0.0)
    return t, _pose(t, plane=np.full_like(t, _deg(70)), elevation=keyframes(t, keys_t, elev),
                    flexion=keyframes(t, keys_t, flex))


def _desk_frame(geometry: ArmGeometry) -> tuple[np.ndarray, float]:
    """Centre of the drawing on the desk (subject frame, from the shoulder) and its height."""
    height = DESK_HEIGHT - geometry.shoulder_height + WRIST_ABOVE_DESK
    reach = geometry.upper_arm_length + geometry.forearm_length
    return np.array([0.12, 0.42 * reach, height]), height


def inverse_kinematics(geometry: ArmGeometry, wrist: np.ndarray, pronation: float) -> np.ndarray:
    """Pose parameters placing the wrist at ``wrist`` (subject frame, m, (M, 3)).

    The elbow swings on its circle of solutions towards a low, lateral, slightly backward
    hint direction, as a seated person's elbow does.  Returns (M, 8) pose parameters.
    """
    la, lf = geometry.upper_arm_length, geometry.forearm_length
    distance = np.linalg.norm(wrist, axis=1)
    if np.any(distance >= la + lf) or np.any(distance <= abs(la - lf)):
        raise ValueError("target out of the arm's reach")
    n = wrist / distance[:, None]
    hint = np.array([0.6, -0.2, -1.0])
    perp = hint - (n @ hint)[:, None] * n
    perp /= np.linalg.norm(perp, axis=1, keepdims=True)
    if geometry.carrying_angle != 0.0:
        upper, hinge_flexion = _oblique_upper_arm(geometry, n, distance, perp)
    else:
        along = (la**2 - lf**2 + distance**2) / (2 * distance)
        radius = np.sqrt(la**2 - along**2)
        elbow = along[:, None] * n + radius[:, None] * perp
        u = elbow / la
        v = (wrist - elbow) / lf
        z = np.cross(u, v)
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        y = np.cross(z, u)
        upper = np.stack([u, y, z], axis=-1)  # subject_from_segment
        hinge_flexion = np.arccos(np.clip(np.sum(u * v, axis=1), -1, 1))
    u = upper[:, :, 0]
    elevation = np.arccos(np.clip(-u[:, 2], -1, 1))
    plane = np.unwrap(np.arctan2(u[:, 1], u[:, 0]))
    # remainder after plane/elevation is Rx(axial)
    c, s = np.cos(plane), np.sin(plane)
    ce, se = np.cos(elevation), np.sin(elevation)
    rz = np.zeros((len(u), 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1
    ry = np.zeros_like(rz)
    ry[:, 0, 0], ry[:, 0, 2], ry[:, 2, 0], ry[:, 2, 2], ry[:, 1, 1] = ce, -se, se, ce, 1
    swing = rz @ ry @ np.transpose(rz, (0, 2, 1)) @ START_POSE
    rest = np.transpose(swing, (0, 2, 1)) @ upper
    axial = np.unwrap(np.arctan2(rest[:, 2, 1], rest[:, 1, 1]))
    pose = np.zeros((len(u), len(POSE_CHANNELS)))
    pose[:, 0], pose[:, 1], pose[:, 2], pose[:, 3] = plane, elevation, axial, hinge_flexion
    pose[:, 4] = pronation
    return pose


def _oblique_upper_arm(geometry: ArmGeometry, target: np.ndarray, distance: np.ndarray,
                       towards: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``subject_from_segment`` of the upper arm (M, 3, 3) and the hinge's flexion (M,), rad,
    placing the wrist at ``distance`` (M,) m along the unit ``target`` (M, 3) on an elbow
    with a carrying angle (:mod:`armtrack.simulate.arm`: ``Ry(-a) Rz(flexion) Ry(-b)``), the
    elbow swung towards the unit ``towards`` (M, 3), normal to the target."""
    la, lf = geometry.upper_arm_length, geometry.forearm_length
    a = CARRYING_AXIS_SHARE * geometry.carrying_angle
    b = geometry.carrying_angle - a
    # the wrist's distance sets the hinge's angle: |la x + lf A x|^2, A00 closed form
    a00 = (distance**2 - la**2 - lf**2) / (2.0 * la * lf)
    flexion = np.arccos(np.clip((a00 + np.sin(a) * np.sin(b)) / (np.cos(a) * np.cos(b)),
                                -1.0, 1.0))
    # the wrist in the upper arm's frame, then the rotation taking it onto the target
    across = np.column_stack([np.cos(flexion) * np.cos(b), np.sin(flexion) * np.cos(b),
                              np.full_like(flexion, np.sin(b))])
    # (M, 3) upper-arm frame: the hinge's lean off the humerus, Ry(-a)
    reach = np.array([la, 0.0, 0.0]) + lf * across @ elementary_rotation(1, -a).T
    reach_unit = reach / np.linalg.norm(reach, axis=1, keepdims=True)
    # the elbow's angle off the target line is the wrist's off the humerus
    cos_alpha = np.clip(reach_unit[:, 0], -1.0, 1.0)
    u = cos_alpha[:, None] * target + np.sqrt(1.0 - cos_alpha**2)[:, None] * towards
    segment_m = reach_unit - reach_unit[:, :1] * np.array([1.0, 0.0, 0.0])
    segment_m /= np.linalg.norm(segment_m, axis=1, keepdims=True)
    subject_m = target - np.sum(target * u, axis=1, keepdims=True) * u
    subject_m /= np.linalg.norm(subject_m, axis=1, keepdims=True)
    x = np.broadcast_to(np.array([1.0, 0.0, 0.0]), segment_m.shape)
    segment = np.stack([x, segment_m, np.cross(x, segment_m)], axis=-1)
    subject = np.stack([u, subject_m, np.cross(u, subject_m)], axis=-1)
    return subject @ np.transpose(segment, (0, 2, 1)), flexion


def _designed_path(geometry, duration, wrist_path) -> tuple[np.ndarray, np.ndarray]:
    """Blend from the start pose to the path start in joint space, then follow the path."""
    t = _grid(duration)
    pronation = _deg(70)
    begin, settle = START_STILL, START_STILL + 2.0
    drawing = t >= settle
    pose = np.zeros((len(t), len(POSE_CHANNELS)))
    pose[drawing] = inverse_kinematics(geometry, wrist_path(t[drawing] - settle), pronation)
    first = pose[drawing][0]
    blend = minimum_jerk((t[~drawing] - begin) / (settle - begin))[:, None]
    start = np.zeros_like(first)
    start[0] = first[0]  # the plane of elevation is free while the arm hangs straight
    pose[~drawing] = start + blend * (first - start)
    return t, pose


def _phase(t: np.ndarray, stop: float, period: float, ramp: float = 1.0) -> np.ndarray:
    """Cycles completed by time t: speed ramps up from rest and back down to rest by ``stop``."""
    dt = 1.0 / INTERNAL_RATE
    speed = smooth_window(t, 0.0, stop, ramp) / period
    return np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * dt)])


@dataclass(frozen=True)
class TracingError:
    """How a subject's wrist strays from a printed path (the designed-path tasks).

    Attributes
    ----------
    scale_sd : float
        Relative error of the traced size, S.D. (the analysis does not fit the size).
    stretch_sd : float
        Relative stretch along a random in-plane direction, S.D. (an oval circle).
    wobble : float
        In-plane wander, m RMS per axis, from 0.1 to 1.5 Hz.
    lift : float
        Out-of-plane wander, m RMS (the hand's pressure on the desk changes).
    """

    scale_sd: float = 0.02
    stretch_sd: float = 0.02
    wobble: float = 0.003
    lift: float = 0.001


TRACING = TracingError()


def _traced(path, centre: np.ndarray, stop: float, rng: np.random.Generator,
            error: TracingError | None):
    """``path`` (tau -> (M, 3) wrist positions on the printed shape) as a subject traces it:
    a little too large or small, a little oval, wandering; still at start and end.  The
    printed path itself when ``error`` is None."""
    if error is None:
        return path
    scale = 1.0 + rng.normal(0.0, error.scale_sd)
    stretch = 1.0 + rng.normal(0.0, error.stretch_sd)
    direction = rng.uniform(0.0, np.pi)
    axis = np.array([np.cos(direction), np.sin(direction), 0.0])
    components = 6
    frequency = rng.uniform(0.1, 1.5, (components, 3))
    phase = rng.uniform(0.0, 2 * np.pi, (components, 3))
    amplitude = np.sqrt(2.0 / components) * np.array([error.wobble, error.wobble, error.lift])

    def traced(tau):
        offset = path(tau) - centre
        offset = scale * (offset + (stretch - 1.0) * (offset @ axis)[:, None] * axis)
        wander = (np.sin(2 * np.pi * tau[:, None, None] * frequency + phase)
                  * amplitude).sum(axis=1)
        return centre + offset + wander * smooth_window(tau, 0.0, stop, 1.0)[:, None]

    return traced


def circle(geometry: ArmGeometry, rng: np.random.Generator, duration: float,
           tracing: TracingError | None = TRACING) -> tuple[np.ndarray, np.ndarray]:
    """The wrist traces a 0.10 m-radius circle on a 0.75 m desk, about 4 s a turn."""
    centre, _ = _desk_frame(geometry)
    period = rng.uniform(3.6, 4.4)
    stop = duration - START_STILL - 2.0 - END_STILL

    def path(tau):
        angle = 2 * np.pi * _phase(tau, stop, period) - np.pi / 2
        return centre + CIRCLE_RADIUS * np.column_stack(
            [np.cos(angle), np.sin(angle), np.zeros_like(angle)])

    return _designed_path(geometry, duration, _traced(path, centre, stop, rng, tracing))


def rectangle(geometry: ArmGeometry, rng: np.random.Generator, duration: float,
              tracing: TracingError | None = TRACING) -> tuple[np.ndarray, np.ndarray]:
    """The wrist traces a 0.20 x 0.14 m rectangle on the desk, stopping at each corner."""
    centre, _ = _desk_frame(geometry)
    width, depth = RECTANGLE_SIZE
    corners = centre + np.array([[-width / 2, -depth / 2, 0], [width / 2, -depth / 2, 0],
                                 [width / 2, depth / 2, 0], [-width / 2, depth / 2, 0]])
    side_time = {0: 1.3, 1: 1.0, 2: 1.3, 3: 1.0}
    scale = rng.uniform(0.9, 1.1)
    stop = duration - START_STILL - 2.0 - END_STILL

    def path(tau):
        times, points, clock, side = [0.0], [corners[0]], 0.0, 0
        while True:
            clock += side_time[side % 4] * scale
            if clock > stop:
                break
            times.append(clock)
            points.append(corners[(side + 1) % 4])
            side += 1
        points = np.array(points)
        return np.column_stack([keyframes(tau, times, list(points[:, k])) for k in range(3)])

    return _designed_path(geometry, duration, _traced(path, centre, stop, rng, tracing))


def intermittent(geometry: ArmGeometry, rng: np.random.Generator,
                 duration: float) -> tuple[np.ndarray, np.ndarray]:
    """A long session: bouts of reaching, shrugging or forearm rotation between rests.

    Each bout starts and ends in the start pose, so the pieces join smoothly.
    """
    t = _grid(duration)
    pose = np.zeros((len(t), len(POSE_CHANNELS)))
    clock = START_STILL
    bouts = (reaching, shrugging, rotation)
    while True:
        clock += rng.uniform(3.0, 15.0)  # rest
        length = rng.uniform(10.0, 16.0)
        if clock + length > duration - END_STILL:
            break
        _, part = bouts[int(rng.integers(len(bouts)))](geometry, rng, length)
        begin = int(round(clock * INTERNAL_RATE))
        pose[begin:begin + len(part)] = part
        clock += length
    return t, pose


_TASK_FUNCTIONS = {"reaching": reaching, "shrugging": shrugging, "rotation": rotation,
                   "circle": circle, "rectangle": rectangle, "lambdacal": lambdacal,
                   "intermittent": intermittent, "humeralrotation": humeral_rotation}


def task_trajectory(task: str, geometry: ArmGeometry, rng: np.random.Generator,
                    duration: float | None = None,
                    tracing: TracingError | None = TRACING,
                    continuous_shrugs: bool = False,
                    abduction_coupling: float = 0.0,
                    abduction_lag: float = 0.0) -> Trajectory:
    """Pose trajectory (8 channels, :data:`~armtrack.simulate.arm.POSE_CHANNELS`) of a task.

    Parameters
    ----------
    task : str
        One of :data:`TASKS`.
    geometry : ArmGeometry
    rng : numpy.random.Generator
        Source of the task's variability (repetition timing and amplitudes).
    duration : float, optional
        s; defaults to :data:`DEFAULT_DURATION` of the task.
    tracing : TracingError or None
        How the subject strays from a printed path (circle, rectangle); None: exactly on it.
    continuous_shrugs : bool
        Shrugging without pauses.
    abduction_coupling, abduction_lag : float
        ``humeralrotation``: the abduction that goes with each radian of the humerus's
        axial rotation, rad per rad, and how far it lags, s (:func:`humeral_rotation`).
    """
    if task not in _TASK_FUNCTIONS:
        raise ValueError(f"unknown task {task!r} (known: {', '.join(TASKS + EXTRA_TASKS)})")
    duration = DEFAULT_DURATION[task] if duration is None else float(duration)
    if duration < START_STILL + END_STILL + 4.0:
        raise ValueError(f"duration {duration} s is too short for task {task!r}")
    if task in ("circle", "rectangle"):
        t, pose = _TASK_FUNCTIONS[task](geometry, rng, duration, tracing)
    elif task == "shrugging":
        t, pose = shrugging(geometry, rng, duration, continuous=continuous_shrugs)
    elif task == "humeralrotation":
        t, pose = humeral_rotation(geometry, rng, duration, abduction_coupling,
                                   abduction_lag)
    else:
        t, pose = _TASK_FUNCTIONS[task](geometry, rng, duration)
    return Trajectory(t, pose)
