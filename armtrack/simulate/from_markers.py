"""Two IMUs synthesised from optical arm markers: what the sensors would have given for a
movement a person really made.

The arm's segments come from anatomical markers (right or left arm):

- elbow centre: midway between the lateral and medial epicondyles; wrist centre: midway
  between the radial and ulnar styloids;
- shoulder (humeral head) centre: ``ACROMION_DROP`` (4 cm) from the acromion marker towards
  the elbow, so it moves with the scapula as the acromion does;
- upper arm frame: x from shoulder to elbow, z towards the lateral epicondyle (made normal to
  x), y = z x x; forearm frame: x from elbow to wrist, y towards the radial styloid (thumb
  side; normal to x) on a right arm and away from it on a left arm, z = x x y.  These are
  the package's segment frames: on a right arm y anterior and z lateral in the start pose
  with the forearm neutral; on a left arm z lateral and y posterior
  (:mod:`armtrack.core.mirror`).  Each side's frames are built from its own markers, not by
  mirroring the other's, and a left arm's forearm rotation is given the right arm's sign
  (the twist negated), so a pronation reads the same on both sides.

The markers are low-passed (``MARKER_LOWPASS_HZ``, zero phase: marker noise would otherwise
dominate the second derivative) and interpolated by quintic splines onto an internal 1 kHz
grid.  A session starts as a recording protocol does: ``CALIBRATION_POSE`` s in the start
pose the tracker expects (arm hanging, elbow extended, forearm neutral, the shoulder where
the recording starts), a ``TRANSITION`` s minimum-jerk move of each segment into the
recording's first pose (slerp; the only motion the markers did not give), then the recorded
movement, eased into over ``EASE`` s (time warped so that it leaves the pose with zero
velocity and acceleration), and eased out into ``END_STILL`` s of its last pose.
The sensors then sit on the segments as the simulator's sensors do (a ``SensorMount`` each)
and their signals go through the same error model (:mod:`armtrack.simulate.sensors`).
Joint centres and angles computed from the same warped markers are the truth.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from scipy.interpolate import make_interp_spline
from scipy.spatial.transform import Rotation

from armtrack.core.arm_frames import arm_segment_frames
from armtrack.core.errors import ArmtrackError
from armtrack.core.mirror import BODY_MIRROR, WORLD_MIRROR
from armtrack.core.rotations import from_rotation
from armtrack.io import bids
from armtrack.io.arm_side import SIDE_FIELD
from armtrack.io.markers import MarkerTable

from .arm import START_POSE, SensorMount
from .increments import orientation_increments, velocity_increments
from .sensors import ImuErrorModel, earth_field, ideal_imu, measured_imu

ACROMION_DROP = 0.04  # m, acromion marker to the humeral head centre
MARKER_LOWPASS_HZ = 8.0
INTERNAL_RATE = 1000.0  # Hz
#: the tracker's start pose held still (arm hanging, elbow extended, forearm neutral), then
#: a minimum-jerk move into the recording's first pose, then the recording eased in
CALIBRATION_POSE, TRANSITION = 2.5, 2.0  # s
START_STILL, EASE, END_STILL = CALIBRATION_POSE + TRANSITION, 1.0, 1.5  # s
#: default labels (kineticstoolkit's and many labs' marker names; R or L appended by side)
LANDMARKS = {"acromion": "Acromion", "lateral_epicondyle": "LateralEpicondyle",
             "medial_epicondyle": "MedialEpicondyle", "radial_styloid": "RadialStyloid",
             "ulnar_styloid": "UlnarStyloid"}
AXES = {"x": 0, "y": 1, "z": 2}


@dataclass
class MarkerArm:
    """Arm segments from markers on a time grid, world frame (z up), m and s.

    Attributes
    ----------
    time : ndarray (N,)
    shoulder, elbow, wrist : ndarray (N, 3)
        Joint centres.
    upper_arm, forearm : ndarray (N, 3, 3)
        ``world_from_segment``.
    """

    time: np.ndarray
    shoulder: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray
    upper_arm: np.ndarray
    forearm: np.ndarray


def landmark_labels(side: str = "right", labels: dict | None = None) -> dict[str, str]:
    """Marker label of each landmark: the defaults with ``R``/``L`` appended, then ``labels``."""
    if side not in ("right", "left"):
        raise ValueError(f"side must be right or left, got {side!r}")
    suffix = "R" if side == "right" else "L"
    return {**{k: v + suffix for k, v in LANDMARKS.items()}, **(labels or {})}


def world_from_lab(up: str) -> np.ndarray:
    """Rotation (3, 3) taking lab coordinates whose vertical is ``up`` (``x``, ``-y``, ...)
    to a z-up frame (a proper rotation: the lab's frame is right-handed)."""
    sign = -1.0 if up.startswith("-") else 1.0
    axis = up.lstrip("+-")
    if axis not in AXES:
        raise ValueError(f"up must be one of x, y, z (optionally signed), got {up!r}")
    k = AXES[axis]
    vertical = np.zeros(3)
    vertical[k] = sign
    first = np.zeros(3)
    first[(k + 1) % 3] = 1.0
    second = np.cross(vertical, first)
    return np.vstack([first, second, vertical])  # rows: world x, y, z in lab coordinates


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _warp(t: np.ndarray, duration: float) -> np.ndarray:
    """Movement time tau (s) at real time ``t`` (s): 0 through the still start, eased in
    over ``EASE`` s (minimum-jerk speed, so the pose is left with zero velocity and
    acceleration), the movement's own clock, eased out, then its end through the still end."""
    def ramp(u):  # EASE x the integral of the speed profile 10u^3 - 15u^4 + 6u^5
        u = np.clip(u, 0.0, 1.0)
        return EASE * (2.5 * u**4 - 3.0 * u**5 + u**6)

    moving = t - START_STILL
    half = ramp(1.0)  # movement time covered while easing (EASE / 2)
    ease_out = EASE + (duration - 2 * half)
    tau = np.where(moving < EASE, ramp(moving / EASE), half + (moving - EASE))
    tau = np.where(moving > ease_out, duration - ramp(1.0 - (moving - ease_out) / EASE), tau)
    return np.clip(tau, 0.0, duration)


def arm_from_markers(table: MarkerTable, *, side: str = "right", up: str = "z",
                     labels: dict | None = None) -> MarkerArm:
    """The arm's segments from a marker table, on the internal 1 kHz grid with the still start
    and end added (module docstring).

    Raises
    ------
    ArmtrackError
        Naming the file: a landmark missing, gaps in one, or a recording too short.
    """
    from armtrack.core.signals import lowpass

    names = landmark_labels(side, labels)
    missing = [f"{k} ({v})" for k, v in names.items() if v not in table.positions]
    if missing:
        raise ArmtrackError(table.source or "markers", f"no marker for {', '.join(missing)}; "
                            "name them with --labels landmark=LABEL")
    rotation = world_from_lab(up)
    fs = table.sampling_frequency
    raw = {}
    for key, label in names.items():
        values = np.asarray(table.positions[label], dtype=float)
        if not np.isfinite(values).all():
            raise ArmtrackError(table.source or "markers", f"marker {label} has gaps "
                                f"({int((~np.isfinite(values[:, 0])).sum())} frames); fill "
                                "them first")
        raw[key] = lowpass(values @ rotation.T, fs, MARKER_LOWPASS_HZ)
    duration = (table.n_frames - 1) / fs
    if duration < 2 * EASE + 1.0:
        raise ArmtrackError(table.source or "markers", f"{duration:.1f} s of markers; at least "
                            f"{2 * EASE + 1.0:.0f} s are needed")
    frames = np.arange(table.n_frames) / fs
    total = START_STILL + duration + EASE + END_STILL
    time = np.arange(int(round(total * INTERNAL_RATE)) + 1) / INTERNAL_RATE
    tau = _warp(time, duration)
    at = {k: make_interp_spline(frames, v, k=5)(tau) for k, v in raw.items()}
    elbow = 0.5 * (at["lateral_epicondyle"] + at["medial_epicondyle"])
    wrist = 0.5 * (at["radial_styloid"] + at["ulnar_styloid"])
    shoulder = at["acromion"] + ACROMION_DROP * _unit(elbow - at["acromion"])
    upper, fore = arm_segment_frames(shoulder, elbow, wrist,
                                     at["lateral_epicondyle"] - at["medial_epicondyle"],
                                     at["radial_styloid"] - at["ulnar_styloid"], side)
    _calibration_start(time, shoulder, elbow, wrist, upper, fore, start_pose_of(side))
    return MarkerArm(time, shoulder, elbow, wrist, upper, fore)


def start_pose_of(side: str) -> np.ndarray:
    """``world_from_segment`` (3, 3) of the start pose facing world y: the simulator's right
    arm's, or its mirror image ``M R D`` for a left arm (:mod:`armtrack.core.mirror`)."""
    if side == "right":
        return START_POSE
    return np.diag(WORLD_MIRROR) @ START_POSE @ np.diag(BODY_MIRROR)


def _calibration_start(time, shoulder, elbow, wrist, upper, fore, pose) -> None:
    """Replace the still start (in place) by the start pose ``pose`` (3, 3), turned about the
    vertical to face the way the upper arm's lateral axis points in the first pose, and the
    move into the first pose."""
    first = int(np.searchsorted(time, START_STILL))  # the recording's first pose from here
    lateral = upper[first, :, 2]
    facing = np.arctan2(lateral[1], lateral[0]) - np.arctan2(pose[1, 2], pose[0, 2])
    start_pose = Rotation.from_euler("z", facing) * Rotation.from_matrix(pose)
    u = np.clip((time[:first] - CALIBRATION_POSE) / TRANSITION, 0.0, 1.0)
    share = 10 * u**3 - 15 * u**4 + 6 * u**5  # minimum jerk: zero rate at both ends
    upper_length = np.linalg.norm(elbow[first] - shoulder[first])
    fore_length = np.linalg.norm(wrist[first] - elbow[first])
    for segment in (upper, fore):
        step = (start_pose.inv() * Rotation.from_matrix(segment[first])).as_rotvec()
        segment[:first] = (start_pose * Rotation.from_rotvec(share[:, None] * step)).as_matrix()
    shoulder[:first] = shoulder[first]
    elbow[:first] = shoulder[first] + upper_length * upper[:first, :, 0]
    wrist[:first] = elbow[:first] + fore_length * fore[:first, :, 0]


def _angular_velocity(rotation: np.ndarray, dt: float) -> np.ndarray:
    """World-frame angular velocity (N, 3), rad/s, of ``world_from_body`` matrices."""
    rates = Rotation.from_matrix(rotation[1:]) * Rotation.from_matrix(rotation[:-1]).inv()
    step = rates.as_rotvec() / dt
    # each step's rate belongs between its samples: average the two around each sample
    return np.vstack([step[:1], 0.5 * (step[1:] + step[:-1]), step[-1:]])


def _period_means(fine: np.ndarray, pick: np.ndarray) -> np.ndarray:
    """Mean of a 1 kHz signal (M, 3) over each sample period ending at ``pick`` (N,)."""
    total = np.vstack([np.zeros((1, fine.shape[1])), np.cumsum(fine, axis=0)])
    begin = np.concatenate([[pick[0]], pick[:-1]])
    width = np.maximum(pick - begin, 1)
    return (total[pick + 1] - total[begin + 1]) / width[:, None] if len(pick) else fine[:0]


def _relative_angles(upper: np.ndarray, fore: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elbow flexion (180 deg less the included angle between the long axes) and forearm
    rotation (the twist about the forearm's axis of its rotation from the upper arm, the
    swing-twist decomposition), rad: the clinical definitions, from the matrices."""
    flexion = np.arccos(np.clip(np.sum(upper[:, :, 0] * fore[:, :, 0], axis=1), -1.0, 1.0))
    relative = Rotation.from_matrix(np.einsum("nji,njk->nik", upper, fore)).as_quat()
    twist = 2.0 * np.arctan2(relative[:, 0], relative[:, 3])  # x part and scalar part
    return flexion, np.unwrap(twist)


def simulate_from_markers(table: MarkerTable, *, side: str = "right", up: str = "z",
                          labels: dict | None = None, fs: float = 100.0, noise: float = 1.0,
                          seed: int = 0, mounts: tuple[SensorMount, SensorMount] | None = None,
                          error_models: dict | None = None, increments: bool = True):
    """A session of two IMUs (``upper_arm``, ``forearm``) driven by the markers' movement.

    Parameters
    ----------
    table : MarkerTable
        Optical markers (m).
    side, up, labels
        The arm, the lab's vertical axis and landmark labels (:func:`arm_from_markers`).
    fs : float
        IMU rate, Hz.
    noise : float
        Scale of the sensor errors (:meth:`ImuErrorModel.wide_range`: the MT9B's errors with
        a current IMU's ranges; fast movements saturate the MT9B).
    seed : int
        Sensor errors and, without ``mounts``, the sensors' rolls about their segments.
    mounts : (SensorMount, SensorMount), optional
        Upper-arm and forearm sensor mounts; 2.5 cm from the distal joints, on the skin
        (4.5 / 3 cm off the bone axis), random roll by default.
    increments : bool
        Also the device's own increments per sample (DeltaQ, DeltaV), as a current IMU
        reports them (:mod:`armtrack.simulate.increments`).

    Returns
    -------
    Session
        IMU recording (task ``markers``), no optical recording, and the truth: joint
        centres, elbow flexion and forearm rotation from the markers, the sensors'
        orientations (the shoulder angles are NaN: no trunk frame is assumed).
    """
    from .session import TRUTH_ANGLE_COLUMNS, TRUTH_POSITION_COLUMNS, Session

    rng = np.random.default_rng([seed, 77])
    arm = arm_from_markers(table, side=side, up=up, labels=labels)
    if mounts is None:
        mounts = (SensorMount(0.025, 0.045, float(rng.uniform(-np.pi, np.pi))),
                  SensorMount(0.025, 0.03, float(rng.uniform(-np.pi, np.pi))))
    upper_length = float(np.median(np.linalg.norm(arm.elbow - arm.shoulder, axis=1)))
    fore_length = float(np.median(np.linalg.norm(arm.wrist - arm.elbow, axis=1)))
    dt = 1.0 / INTERNAL_RATE
    n = int(np.floor(arm.time[-1] * fs + 1e-9)) + 1
    pick = np.round(np.arange(n) / fs * INTERNAL_RATE).astype(int)
    field_world = earth_field()
    streams = rng.spawn(2)
    error_models = dict(error_models or {})
    points, truth = {}, {"time": np.arange(n) / fs}
    proximal = {"upper_arm": arm.shoulder, "forearm": arm.elbow}
    segments = {"upper_arm": arm.upper_arm, "forearm": arm.forearm}
    for index, (name, mount, length) in enumerate(zip(
            ("upper_arm", "forearm"), mounts, (upper_length, fore_length), strict=True)):
        segment = segments[name]
        sensor = np.einsum("nij,jk->nik", segment, mount.segment_from_sensor())
        position = proximal[name] + np.einsum("nij,j->ni", segment, mount.offset(length))
        acceleration = np.gradient(np.gradient(position, dt, axis=0), dt, axis=0)
        omega = _angular_velocity(sensor, dt)
        ideal = ideal_imu(sensor[pick], omega[pick], acceleration[pick], field_world)
        model = error_models.get(name) or ImuErrorModel.wide_range(noise)
        acc, gyr, mag = measured_imu(*ideal, model, fs, streams[index])
        points[name] = bids.TrackedPoint(name, acc=acc, gyr=gyr, mag=mag)
        if increments:
            points[name].delta_q = orientation_increments(sensor[pick], gyr - ideal[1], fs)
            force = ideal_imu(sensor, omega, acceleration, field_world)[0]
            points[name].delta_v = velocity_increments(_period_means(force, pick),
                                                       acc - ideal[0], fs)
        quat = from_rotation(Rotation.from_matrix(sensor[pick]))
        for k, c in enumerate("wxyz"):
            truth[f"{name}_q{c}"] = quat[:, k]
    start = pick[0]
    for joint in ("wrist", "elbow", "shoulder"):
        values = getattr(arm, joint)[pick] - arm.shoulder[start]
        for k, axis in enumerate("xyz"):
            truth[f"{joint}_{axis}"] = values[:, k]
    flexion, rotation = _relative_angles(arm.upper_arm[pick], arm.forearm[pick])
    if side == "left":  # the right arm's sign: the mirror image's twist
        rotation = -rotation
    truth["elbow_flexion"] = np.rad2deg(flexion)
    truth["forearm_rotation"] = np.rad2deg(rotation - rotation[0])
    for column in ("shoulder_plane_of_elevation", "shoulder_elevation",
                   "shoulder_axial_rotation"):
        truth[column] = np.nan
    columns = ["time", *TRUTH_POSITION_COLUMNS, *TRUTH_ANGLE_COLUMNS] + [
        f"{s}_q{c}" for s in ("upper_arm", "forearm") for c in "wxyz"]
    imu = bids.Recording(
        sampling_frequency=float(fs), points=points, task="markers", tracking_system="imu",
        metadata={"Manufacturer": "armtrack simulator", "ManufacturersModelName": "MT9B-like",
                  "TaskDescription": f"IMUs synthesised from the markers of {table.source}",
                  "TrackedPointsCount": 2, "SoftwareFilters": "n/a",
                  bids.SAMPLE_TIMING_FIELD: "instant", SIDE_FIELD: side})
    info = {"task": "markers", "source": str(table.source), "side": side, "up": up,
            "seed": seed, "noise": noise, "imu_sampling_frequency": fs,
            "measured_lengths_m": {"upper_arm_length": upper_length,
                                   "forearm_length": fore_length},
            "mounts": {"upper_arm": asdict(mounts[0]), "forearm": asdict(mounts[1])},
            "still_start_s": START_STILL, "ease_s": EASE, "still_end_s": END_STILL,
            "marker_lowpass_hz": MARKER_LOWPASS_HZ}
    return Session(imu=imu, optical=None, truth=pd.DataFrame(truth)[columns], info=info)
