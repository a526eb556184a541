"""Simulated sessions: IMUs, optical reference and ground truth, written as BIDS-Motion."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from armtrack.core import mirror
from armtrack.core.errors import ArmtrackError
from armtrack.core.rotations import from_rotation
from armtrack.io import arm_side, bids

from .arm import ArmGeometry, SensorMount, arm_state, elbow_angles, isb_shoulder_angles
from .increments import orientation_increments, velocity_increments
from .optical import (
    MARKERS,
    OpticalSettings,
    corrupt_markers,
    marker_positions,
    random_lab_transform,
)
from .realism import (
    Realism,
    adjust_error_model,
    adjust_geometry,
    adjust_trajectory,
    measured_lengths,
    random_gradient,
)
from .sensors import ImuErrorModel, earth_field, ideal_imu, measured_imu
from .skin import SkinSensor
from .tasks import START_STILL, TASKS, TRACING, TracingError, task_trajectory

TRUTH_POSITION_COLUMNS = [f"{joint}_{axis}" for joint in ("wrist", "elbow", "shoulder")
                          for axis in "xyz"]
TRUTH_ANGLE_COLUMNS = ["elbow_flexion", "forearm_rotation", "shoulder_plane_of_elevation",
                       "shoulder_elevation", "shoulder_axial_rotation"]
SENSORS = ("upper_arm", "forearm")


@dataclass
class Session:
    """One simulated session.

    Attributes
    ----------
    imu : bids.Recording
        Tracked points ``upper_arm`` and ``forearm`` with ACCEL, GYRO, MAGN.
    optical : bids.Recording or None
        Markers (POS) in the lab frame at the optical rate and clock.
    truth : DataFrame
        At the IMU sample times: ``time`` (s), joint centres (m, world axes, origin at the
        start shoulder), angles (deg), sensor orientations ``<sensor>_q{w,x,y,z}``.
    info : dict
        Everything the tracker is not told: geometry, sensor mounts, lab transform, clock
        offset, error models, seed.
    """

    imu: bids.Recording
    optical: bids.Recording | None
    truth: pd.DataFrame
    info: dict = field(default_factory=dict)


def simulate_task(task: str, geometry: ArmGeometry | None = None, *, fs: float = 25.0,
                  noise: float = 1.0, seed: int = 0, duration: float | None = None,
                  optical: OpticalSettings | bool = True, field_strength: float = 50.0,
                  inclination_deg: float = 64.0,
                  error_models: dict[str, ImuErrorModel] | None = None,
                  tracing: TracingError | None = TRACING,
                  sample_timing: str = "instant", realism: Realism | None = None,
                  increments: bool = False, side: str = "right",
                  abduction_coupling: float = 0.0, abduction_lag: float = 0.0) -> Session:
    """Simulate one task for one subject.

    Parameters
    ----------
    task : str
        One of :data:`~armtrack.simulate.tasks.TASKS`.
    geometry : ArmGeometry, optional
        Subject geometry; defaults to :class:`ArmGeometry` ().
    fs : float
        IMU sampling rate, Hz.
    noise : float
        Scale of all IMU stochastic errors (0 = ideal sensors); ignored for sensors given
        in ``error_models``.
    seed : int
        Seeds everything (motion variability, sensor errors, optical errors).
    duration : float, optional
        s; the task's default otherwise.
    optical : OpticalSettings or bool
        Optical reference settings, True for defaults, False for none.
    field_strength, inclination_deg : float
        Earth magnetic field, uT and deg.
    error_models : dict, optional
        ``{"upper_arm": ImuErrorModel, "forearm": ImuErrorModel}``.
    tracing : TracingError or None
        The subject's deviation from a printed path (designed-path tasks); None traces
        it exactly.
    sample_timing : {"instant", "interval"}
        ``instant``: each IMU row is the ideal signal at its time; ``interval``: the mean
        over the sample period ending there, as a sensor's decimation filter reports it
        (:data:`INTERVAL_SUBSTEPS` instants a period).  Written to the sidecar as
        ``SampleTiming``.
    realism : Realism, optional
        Effects of real people and sensors (:mod:`armtrack.simulate.realism`); none by
        default (the idealised profile).  Its ``period_means`` sets ``sample_timing``.
    increments : bool
        Also record the device's own increments per sample, as an Xsens MTi reports them
        (DeltaQ and DeltaV, :mod:`armtrack.simulate.increments`), with the same sensor errors
        as the row's rate and specific force.
    side : {"right", "left"}
        The arm.  A left arm is the mirror image of the right arm the same arguments give
        (:func:`mirrored_session`): a person's two sides are mirror images, and every effect
        of the realistic profile is drawn from a distribution the mirror leaves unchanged.
    abduction_coupling, abduction_lag : float
        ``humeralrotation``: abduction with the humerus's axial rotation, rad per rad, and
        how far it lags behind, s (how a subject strays from a pure axial rotation).

    Returns
    -------
    Session
    """
    side = arm_side.check_side(side, "simulate")
    if sample_timing not in ("instant", "interval"):
        raise ValueError(f"unknown sample timing {sample_timing!r} (instant or interval)")
    geometry = geometry or ArmGeometry()
    realism = realism or Realism.ideal()
    if realism.period_means:
        sample_timing = "interval"
    streams = np.random.default_rng(seed).spawn(5)
    # the effects draw from a stream of their own: the idealised session stays as it was
    extra = np.random.default_rng([seed, 2008]).spawn(6)
    true_geometry = geometry
    geometry = adjust_geometry(geometry, realism, extra[0])
    trajectory = task_trajectory(task, geometry, streams[0], duration, tracing,
                                 continuous_shrugs=realism.continuous_shrugs,
                                 abduction_coupling=abduction_coupling,
                                 abduction_lag=abduction_lag)
    if realism.any():
        # a λ calibration is made with the shoulder held still: no scapular motion there
        moving_shoulder = replace(realism, protraction=realism.protraction and
                                  task != "lambdacal")
        trajectory = adjust_trajectory(trajectory, moving_shoulder, extra[1], START_STILL)
    length = trajectory.t1
    n = int(np.floor(length * fs + 1e-9))
    time = np.arange(n) / fs
    state = arm_state(geometry, trajectory, time)
    field_world = earth_field(field_strength, inclination_deg)
    # the room's field: one gradient for both sensors (from a stream of its own, so that
    # the other draws stay as they were)
    gradient = (random_gradient(np.random.default_rng([seed, 2008, 1]))
                if realism.field_gradient else None)

    error_models = dict(error_models or {})
    points, truth = {}, {"time": time}
    for index, name in enumerate(SENSORS):
        mount: SensorMount = getattr(geometry, f"{name}_sensor")
        segment = getattr(state, name)
        rotation = segment.rotation @ mount.segment_from_sensor()
        acceleration = getattr(state, f"{name}_sensor_acceleration")
        if realism.soft_tissue or realism.field_gradient:
            sensor = SkinSensor(geometry, trajectory, name, field_world, realism,
                                extra[2 + index], gradient)
            ideal = sensor.period_means(time, fs) if sample_timing == "interval" \
                else sensor.ideal(time)
            rotation = sensor.rotation(time)
        elif sample_timing == "interval":
            ideal = _period_means(geometry, trajectory, time, fs, name, field_world)
        else:
            ideal = ideal_imu(rotation, segment.angular_velocity, acceleration, field_world)
        if name not in error_models:
            error_models[name] = adjust_error_model(ImuErrorModel(noise=noise), realism,
                                                    extra[4 + index])
        model = error_models[name]
        acc, gyr, mag = measured_imu(*ideal, model, fs, streams[1 + index])
        points[name] = bids.TrackedPoint(name, acc=acc, gyr=gyr, mag=mag)
        if increments:
            if sample_timing == "interval":
                force = ideal[0]
            elif realism.soft_tissue or realism.field_gradient:
                force = sensor.period_means(time, fs)[0]
            else:
                force = _period_means(geometry, trajectory, time, fs, name, field_world)[0]
            points[name].delta_q = orientation_increments(rotation, gyr - ideal[1], fs)
            points[name].delta_v = velocity_increments(force, acc - ideal[0], fs)
        quat = from_rotation(Rotation.from_matrix(rotation))
        for k, c in enumerate("wxyz"):
            truth[f"{name}_q{c}"] = quat[:, k]

    for joint in ("wrist", "elbow", "shoulder"):
        for k, axis in enumerate("xyz"):
            truth[f"{joint}_{axis}"] = getattr(state, joint)[:, k]
    angles = np.rad2deg(isb_shoulder_angles(state.pose))
    flexion, rotation = elbow_angles(state)
    truth["elbow_flexion"] = np.rad2deg(flexion)
    # forearm rotation relative to the start pose (neutral is not observable)
    truth["forearm_rotation"] = np.rad2deg(rotation - rotation[0])
    truth["shoulder_plane_of_elevation"] = angles[:, 0]
    truth["shoulder_elevation"] = angles[:, 1]
    truth["shoulder_axial_rotation"] = angles[:, 2]
    columns = ["time", *TRUTH_POSITION_COLUMNS, *TRUTH_ANGLE_COLUMNS] + [
        f"{s}_q{c}" for s in SENSORS for c in "wxyz"]
    truth_frame = pd.DataFrame(truth)[columns]

    imu = bids.Recording(
        sampling_frequency=float(fs), points=points, task=task, tracking_system="imu",
        metadata={"Manufacturer": "armtrack simulator", "ManufacturersModelName": "MT9B-like",
                  "TaskDescription": f"simulated {task}", "TrackedPointsCount": 2,
                  "SoftwareFilters": "n/a", bids.SAMPLE_TIMING_FIELD: sample_timing,
                  arm_side.SIDE_FIELD: "right"})

    lengths = measured_lengths(true_geometry, realism, extra[1])
    info = {
        "task": task, "side": "right", "seed": seed, "noise": noise,
        "imu_sampling_frequency": fs,
        "realism": realism.name, "sample_timing": sample_timing,
        "measured_lengths_m": {"upper_arm_length": lengths[0], "forearm_length": lengths[1]},
        "geometry": {**asdict(geometry)},
        "earth_field_uT": field_world.tolist(),
        "error_models": {k: m.describe() for k, m in error_models.items()},
        **({"abduction_coupling": abduction_coupling, "abduction_lag_s": abduction_lag}
           if abduction_coupling else {}),
    }

    optical_recording = None
    if optical:
        settings = optical if isinstance(optical, OpticalSettings) else OpticalSettings()
        rng = streams[3]
        if settings.lab_rotation is None:
            settings.lab_rotation, settings.lab_translation = random_lab_transform(rng)
        ofs = settings.sampling_frequency
        n_opt = int(np.floor((length + settings.lead + settings.lag) * ofs))
        optical_time = np.arange(n_opt) / ofs
        imu_time = optical_time - settings.clock_offset
        opt_state = arm_state(geometry, trajectory, imu_time)
        markers = marker_positions(geometry, opt_state, streams[4], settings.soft_tissue)
        markers = corrupt_markers(markers, settings, rng)
        optical_recording = bids.Recording(
            sampling_frequency=ofs, task=task, tracking_system="optical",
            points={m: bids.TrackedPoint(m, pos=markers[m]) for m in MARKERS},
            metadata={"Manufacturer": "armtrack simulator",
                      "TaskDescription": f"simulated {task}, optical reference",
                      "SpatialAxes": "n/a", "TrackedPointsCount": len(MARKERS)})
        info["optical"] = {
            "sampling_frequency": ofs, "clock_offset_s": settings.clock_offset,
            "lab_from_world_rotation": np.asarray(settings.lab_rotation).tolist(),
            "lab_from_world_translation_m": np.asarray(settings.lab_translation).tolist(),
            "marker_noise_m": settings.marker_noise, "soft_tissue_m": settings.soft_tissue,
        }
    session = Session(imu=imu, optical=optical_recording, truth=truth_frame, info=info)
    return mirrored_session(session) if side == "left" else session


def mirrored_session(session: Session) -> Session:
    """The session of the mirror-image arm (a right arm's as a left arm's, and back).

    Everything is mirrored as :mod:`armtrack.core.mirror` defines it: the IMUs' signals, the
    truth's joint centres (world) and sensor orientations, the optical markers in the lab
    (its x negated; the lab is y up, so a vertical mirror plane).  The truth's angles stay:
    they are defined on the right arm for either side (Wu et al. 2005).
    """
    side = "left" if session.info.get("side", "right") == "right" else "right"
    imu = arm_side.mirror_recording(session.imu)
    imu.metadata[arm_side.SIDE_FIELD] = side
    truth = session.truth.copy()
    for joint in ("wrist", "elbow", "shoulder"):
        columns = [f"{joint}_{axis}" for axis in "xyz"]
        truth[columns] = mirror.mirror_positions(truth[columns].to_numpy())
    for sensor in SENSORS:
        columns = [f"{sensor}_q{c}" for c in "wxyz"]
        truth[columns] = mirror.mirror_orientations(truth[columns].to_numpy())
    info = {**session.info, "side": side}
    optical = None
    if session.optical is not None:
        optical = arm_side.mirror_recording(session.optical)
        lab = np.diag(mirror.WORLD_MIRROR)  # the lab's x negated
        rotation = np.asarray(info["optical"]["lab_from_world_rotation"])
        translation = np.asarray(info["optical"]["lab_from_world_translation_m"])
        info["optical"] = {**info["optical"],
                           "lab_from_world_rotation": (lab @ rotation @ np.diag(
                               mirror.WORLD_MIRROR)).tolist(),
                           "lab_from_world_translation_m": (lab @ translation).tolist()}
    return Session(imu=imu, optical=optical, truth=truth, info=info)


#: instants averaged over each sample period for period-mean samples
INTERVAL_SUBSTEPS = 8


def _period_means(geometry, trajectory, time, fs, name, field_world):
    """Ideal (acc, gyr, mag) of a sensor, each row the mean over the period ending at its
    time (instants at the middle of ``INTERVAL_SUBSTEPS`` equal parts; before 0 the start
    pose, which is still)."""
    offsets = (np.arange(INTERVAL_SUBSTEPS) + 0.5) / INTERVAL_SUBSTEPS - 1.0
    fine = np.clip((time[:, None] + offsets[None, :] / fs).ravel(), 0.0, None)
    state = arm_state(geometry, trajectory, fine)
    mount: SensorMount = getattr(geometry, f"{name}_sensor")
    segment = getattr(state, name)
    rotation = segment.rotation @ mount.segment_from_sensor()
    ideal = ideal_imu(rotation, segment.angular_velocity,
                      getattr(state, f"{name}_sensor_acceleration"), field_world)
    return tuple(x.reshape(len(time), INTERVAL_SUBSTEPS, 3).mean(axis=1) for x in ideal)


def truth_path(root: str | Path, subject: str, task: str) -> Path:
    """Where the ground truth of a simulated recording lives (a derivatives dataset)."""
    return (Path(root) / "derivatives" / "simulation" / f"sub-{subject}" / "motion"
            / f"sub-{subject}_task-{task}_truth.tsv")


def write_session(root: str | Path, subject: str, session: Session, *,
                  overwrite: bool = False) -> dict[str, Path]:
    """Write a session's IMU, optical and truth files into a BIDS-Motion dataset."""
    root = Path(root)
    task = session.imu.task
    written = {"imu": bids.write_motion(bids.motion_path(root, subject, task, "imu"),
                                        session.imu, overwrite=overwrite)}
    if session.optical is not None:
        written["optical"] = bids.write_motion(
            bids.motion_path(root, subject, task, "optical"), session.optical,
            overwrite=overwrite)
    truth_file = truth_path(root, subject, task)
    if truth_file.exists() and not overwrite:
        raise ArmtrackError(truth_file, "exists already; not overwritten")
    truth_file.parent.mkdir(parents=True, exist_ok=True)
    session.truth.to_csv(truth_file, sep="\t", index=False, float_format="%.10g")
    truth_file.with_suffix(".json").write_text(json.dumps(session.info, indent=2) + "\n")
    written["truth"] = truth_file
    return written


def random_geometry(rng: np.random.Generator, digits: int | None = None) -> ArmGeometry:
    """A subject drawn at random: segment lengths (upper arm 0.27-0.33 m, forearm
    0.24-0.29 m), sensors 2-3 cm from the distal joint and 4-5 cm (upper arm) or 2.5-3.5 cm
    (forearm) off the bone at any roll, any facing, the shoulder 1.0-1.1 m high.  Lengths
    (m) rounded to ``digits`` when given (a participants.tsv's precision)."""
    def length(low, high):
        value = float(rng.uniform(low, high))
        return value if digits is None else round(value, digits)

    return ArmGeometry(
        upper_arm_length=length(0.27, 0.33), forearm_length=length(0.24, 0.29),
        upper_arm_sensor=SensorMount(distance_from_joint=length(0.02, 0.03),
                                     skin_radius=length(0.04, 0.05),
                                     roll=float(rng.uniform(-np.pi, np.pi))),
        forearm_sensor=SensorMount(distance_from_joint=length(0.02, 0.03),
                                   skin_radius=length(0.025, 0.035),
                                   roll=float(rng.uniform(-np.pi, np.pi))),
        facing=float(rng.uniform(-np.pi, np.pi)), shoulder_height=length(1.0, 1.1))


def demo_subjects(seed: int = 2008, count: int = 4) -> dict[str, tuple[ArmGeometry, int]]:
    """``count`` demo subjects (``01``, ``02``, ...) with different segment lengths, sensor
    mounts and seeds; the first four are the demo's whatever ``count`` is."""
    rng = np.random.default_rng(seed)
    subjects = {}
    for i in range(count):
        geometry = random_geometry(rng, digits=3)
        subjects[f"{i + 1:02d}"] = (geometry, int(rng.integers(0, 2**31)))
    return subjects


def demo_side(subject: str) -> str:
    """The demo subject's arm: even-numbered subjects (02, 04, ...) are left arms, as half
    of the patients' affected arms are."""
    return "left" if int(subject) % 2 == 0 else "right"


def make_demo(root: str | Path, *, fs: float = 25.0, tasks=TASKS, subjects=None,
              overwrite: bool = False, progress: bool = False,
              profile: str = "realistic", n_subjects: int = 4) -> Path:
    """Generate the demo dataset (4 subjects x all tasks, IMU + optical + truth; subjects 02
    and 04 are left arms, :func:`demo_side`).

    ``profile`` is ``realistic`` (every effect of :mod:`armtrack.simulate.realism`, the
    lengths in participants.tsv tape-measured; the default, as people and sensors are) or
    ``ideal``.
    Deterministic: the same call always writes the same files.  ``n_subjects`` makes a larger
    simulated study (the first four subjects unchanged).
    """
    root = Path(root)
    realism = Realism.profile(profile)
    chosen = demo_subjects(count=n_subjects)
    if subjects is not None:
        chosen = {k: v for k, v in chosen.items() if k in subjects}
    bids.write_dataset_description(root, f"armtrack demo (simulated, {profile} profile)",
                                   "armtrack simulate")
    measured = {s: measured_lengths(g, realism, np.random.default_rng([seed, 1]))
                for s, (g, seed) in chosen.items()}
    participants = pd.DataFrame(
        {"upper_arm_length": [measured[s][0] for s in chosen],
         "forearm_length": [measured[s][1] for s in chosen],
         arm_side.SIDE_COLUMN: [demo_side(s) for s in chosen]},
        index=list(chosen))
    bids.write_participants(root, participants)
    derivative = root / "derivatives" / "simulation"
    bids.write_dataset_description(derivative, "armtrack demo ground truth", "armtrack simulate",
                                   dataset_type="derivative")
    jobs = [(s, t) for s in chosen for t in tasks]
    iterator = jobs
    if progress:
        from tqdm import tqdm
        iterator = tqdm(jobs, desc="simulating", unit="recording")
    for subject, task in iterator:
        geometry, seed = chosen[subject]
        session = simulate_task(task, geometry, fs=fs, seed=seed + TASKS.index(task),
                                realism=realism, side=demo_side(subject))
        write_session(root, subject, session, overwrite=overwrite)
    return root
