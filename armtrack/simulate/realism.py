"""What real people and real sensors add to a simulated session, each effect switchable.

The simulator models people and sensors, never the tracker: an effect here is there because
arms and IMUs behave so, with magnitudes from the literature where a source exists.

======================  ==============================================================
effect                  what it does (source of the magnitude)
======================  ==============================================================
``strap_tilt``          each sensor's x axis up to 5 deg off its bone (a strap is never
                        exact; the project's sensor-mounting convention)
``mount_spread``        sensors 2-6 cm from the distal joint and 3-5 cm off the bone axis
                        (the mounting convention; Zhou et al. placed them at 2 cm)
``relaxed_start``       the static start is a relaxed arm: 3-8 deg abducted, elbow 4-12 deg
                        flexed, forearm within 10 deg of neutral, with about 1 deg of
                        postural sway (quiet-standing sway, e.g. Winter 1995)
``soft_tissue``         the upper-arm skin follows about 70 % of humeral axial rotation and
                        the distal forearm about 90 % of pronation (Cutti et al. 2005,
                        Müller et al. 2017), plus a damped 5-8 Hz skin wobble of the
                        sensor driven by its acceleration (wobbling-mass frequencies of
                        soft tissue, mm-level)
``length_error``        the lengths written to participants.tsv are tape measures, off by
                        about 1 cm (S.D.) each
``gyro_drift``          gyroscope bias random walk of 0.05 deg/s/sqrt(s) and a warm-up
                        drift of about 0.2 deg/s over the first minutes (MEMS data
                        sheets: in-run bias instability and turn-on drift)
``acc_calibration``     accelerometer scale errors of 0.5 % and misalignment of 0.5 deg
``field_gradient``      an indoor magnetic field gradient of about 15 uT/m, the room's
                        (one field for both sensors), and residual hard iron of 1.5 uT
                        (indoor surveys near furniture and steel; de Vries et al. 2009)
``period_means``        rows are the mean over the sample period ending at their time, as
                        a sensor's decimation filter reports them
``protraction``         the shoulder protracts by 2-3 cm and rises by about 2 cm with each
                        reach (scapulohumeral rhythm; Inman et al. 1944)
``continuous_shrugs``   shrugs follow each other without pauses
``end_mid_movement``    the recording stops during the last movement, not at rest
``carrying_angle``      the elbow's hinge is oblique to both bones: the straight arm's
                        forearm leans 14 +- 3.5 deg laterally (valgus), less as it flexes
                        (Van Roy et al. 2005: 11.6 +- 3.2 deg in men, 16.7 +- 2.6 in
                        women, turning into about 2 deg of varus at full flexion)
======================  ==============================================================

:meth:`Realism.ideal` switches everything off (the simulator's idealised profile),
:meth:`Realism.realistic` everything on, :meth:`Realism.only` one effect.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

#: effect names, in the order of the table above
EFFECTS = ("strap_tilt", "mount_spread", "relaxed_start", "soft_tissue", "length_error",
           "gyro_drift", "acc_calibration", "field_gradient", "period_means", "protraction",
           "continuous_shrugs", "end_mid_movement", "carrying_angle")
PROFILES = ("ideal", "realistic")


@dataclass
class Realism:
    """Which realistic effects a simulation includes (see the module docstring)."""

    strap_tilt: bool = False
    mount_spread: bool = False
    relaxed_start: bool = False
    soft_tissue: bool = False
    length_error: bool = False
    gyro_drift: bool = False
    acc_calibration: bool = False
    field_gradient: bool = False
    period_means: bool = False
    protraction: bool = False
    continuous_shrugs: bool = False
    end_mid_movement: bool = False
    carrying_angle: bool = False

    @classmethod
    def ideal(cls) -> Realism:
        """No effect: the idealised profile."""
        return cls()

    @classmethod
    def realistic(cls) -> Realism:
        """Every effect."""
        return cls(**{name: True for name in EFFECTS})

    @classmethod
    def only(cls, effect: str) -> Realism:
        """One effect alone."""
        if effect not in EFFECTS:
            raise ValueError(f"unknown effect {effect!r} (known: {', '.join(EFFECTS)})")
        return cls(**{effect: True})

    @classmethod
    def profile(cls, name: str) -> Realism:
        """``ideal`` or ``realistic``."""
        if name not in PROFILES:
            raise ValueError(f"unknown profile {name!r} (known: {', '.join(PROFILES)})")
        return cls.realistic() if name == "realistic" else cls.ideal()

    @property
    def name(self) -> str:
        on = [f.name for f in fields(self) if getattr(self, f.name)]
        if not on:
            return "ideal"
        return "realistic" if len(on) == len(EFFECTS) else "+".join(on)

    def any(self) -> bool:
        return any(getattr(self, f.name) for f in fields(self))


# ------------------------------------------------------------------ magnitudes
STRAP_TILT_MAX = np.deg2rad(5.0)
DISTANCE_RANGE = (0.02, 0.06)     # m from the distal joint
RADIUS_RANGE = (0.03, 0.05)       # m off the bone axis
ABDUCTION_RANGE = np.deg2rad([3.0, 8.0])
FLEXION_RANGE = np.deg2rad([4.0, 12.0])
PRONATION_RANGE = np.deg2rad(10.0)
SWAY_AMPLITUDE = np.deg2rad(1.0)
SKIN_AXIAL_FOLLOW = {"upper_arm": 0.7, "forearm": 0.9}
WOBBLE_HZ = (5.0, 8.0)
WOBBLE_DAMPING = 0.3
LENGTH_ERROR_SD = 0.01            # m
GYRO_RANDOM_WALK = np.deg2rad(0.05)   # rad/s/sqrt(s)
GYRO_WARMUP = np.deg2rad(0.2)         # rad/s
GYRO_WARMUP_TIME = 120.0              # s, time constant
ACC_SCALE = 0.005
ACC_MISALIGNMENT = np.deg2rad(0.5)
FIELD_GRADIENT = 15.0             # uT/m (Frobenius norm of the gradient tensor)
HARD_IRON = 1.5                   # uT
PROTRACTION = (0.02, 0.03)        # m forward at full reach
SHOULDER_RISE = 0.02              # m up at full reach
CARRYING_ANGLE = (np.deg2rad(14.0), np.deg2rad(3.5))   # mean and S.D. (Van Roy et al. 2005)
CARRYING_ANGLE_RANGE = np.deg2rad([7.0, 22.0])         # the normal range (Atkinson and
                                                       # Elftman 1945)


def random_gradient(rng: np.random.Generator, norm: float = FIELD_GRADIENT) -> np.ndarray:
    """A magnetic field gradient tensor (3, 3), uT/m: symmetric and traceless, as a field
    without currents must be (curl-free and divergence-free), of Frobenius norm ``norm``."""
    a = rng.standard_normal((3, 3))
    g = 0.5 * (a + a.T)
    g -= np.trace(g) / 3.0 * np.eye(3)
    return norm * g / np.linalg.norm(g)


def wobble(acceleration: np.ndarray, fs: float, frequency: float,
           damping: float = WOBBLE_DAMPING) -> np.ndarray:
    """Acceleration (N, 3) of a skin-mounted mass on a damped spring, relative to the bone
    under it, driven by the bone's acceleration (N, 3) sampled at ``fs`` Hz: the sensor moves
    by ``d`` with ``d'' + 2 z w d' + w^2 d = -a``, so ``D''/A = -s^2 / (s^2 + 2 z w s + w^2)``
    (bilinear transform; ``fs`` well above ``frequency``)."""
    from scipy import signal

    omega = 2.0 * np.pi * frequency
    b, a = signal.bilinear([-1.0, 0.0, 0.0], [1.0, 2.0 * damping * omega, omega**2], fs)
    return signal.lfilter(b, a, acceleration, axis=0)


# ------------------------------------------------------------------ applying the effects
def adjust_geometry(geometry, realism: Realism, rng: np.random.Generator):
    """The subject's geometry with the sensors where a person straps them."""
    from dataclasses import replace

    mounts = {}
    for name in ("upper_arm_sensor", "forearm_sensor"):
        mount = getattr(geometry, name)
        if realism.mount_spread:
            mount = replace(mount, distance_from_joint=float(rng.uniform(*DISTANCE_RANGE)),
                            skin_radius=float(rng.uniform(*RADIUS_RANGE)))
        if realism.strap_tilt:
            direction = rng.uniform(0.0, 2.0 * np.pi)
            size = STRAP_TILT_MAX * np.sqrt(rng.uniform())  # uniform over the 5 deg disc
            mount = replace(mount, tilt=(float(size * np.cos(direction)),
                                         float(size * np.sin(direction))))
        mounts[name] = mount
    if realism.carrying_angle:  # drawn after the mounts: their draws stay as they were
        carrying = float(np.clip(rng.normal(*CARRYING_ANGLE), *CARRYING_ANGLE_RANGE))
        return replace(geometry, carrying_angle=carrying, **mounts)
    return replace(geometry, **mounts)


def adjust_trajectory(trajectory, realism: Realism, rng: np.random.Generator,
                      still: float):
    """The task's pose trajectory as a relaxed, swaying person with a moving shoulder
    blade performs it; ``still`` s of static start."""
    from .arm import POSE_CHANNELS
    from .profiles import Trajectory, minimum_jerk

    t, pose = trajectory.t, trajectory.values.copy()
    channel = {name: k for k, name in enumerate(POSE_CHANNELS)}
    start_elevation = pose[0, channel["elevation"]]
    if realism.protraction:
        # the scapula protracts and rises as the arm elevates (scapulohumeral rhythm)
        reach = np.clip((pose[:, channel["elevation"]] - start_elevation) / np.deg2rad(90.0),
                        0.0, 1.0)
        pose[:, channel["shoulder_y"]] += rng.uniform(*PROTRACTION) * reach
        pose[:, channel["shoulder_z"]] += SHOULDER_RISE * reach
    if realism.relaxed_start:
        pose[:, channel["elevation"]] += rng.uniform(*ABDUCTION_RANGE)
        pose[:, channel["flexion"]] += rng.uniform(*FLEXION_RANGE)
        pose[:, channel["pronation"]] += rng.uniform(-PRONATION_RANGE, PRONATION_RANGE)
        for name in ("plane", "elevation"):  # postural sway: slow, about a degree
            frequencies = rng.uniform(0.1, 0.4, 3)
            phases = rng.uniform(0.0, 2.0 * np.pi, 3)
            sway = np.sum(np.sin(2 * np.pi * frequencies[:, None] * t[None, :]
                                 + phases[:, None]), axis=0)
            pose[:, channel[name]] += SWAY_AMPLITUDE / np.sqrt(3 / 2) * sway / 3 * \
                minimum_jerk(t / 1.0)  # from rest, so the spline starts smooth
    if realism.end_mid_movement:
        moving = np.flatnonzero(np.any(np.abs(np.diff(pose, axis=0)) > 1e-7, axis=1))
        if len(moving):
            last = t[moving[-1]]
            first = max(still + 2.0, t[moving[0]])
            stop = rng.uniform(max(first, last - 4.0), last - 0.5) if last - 0.5 > first \
                else last
            keep = t <= stop
            t, pose = t[keep], pose[keep]
    return Trajectory(t, pose)


def adjust_error_model(model, realism: Realism, rng: np.random.Generator):
    """The sensor's error model with in-run drift, calibration residue and hard iron."""
    from dataclasses import replace

    if realism.gyro_drift:
        model = replace(model, gyr=replace(model.gyr, bias_random_walk=GYRO_RANDOM_WALK,
                                           warmup_drift=GYRO_WARMUP / np.sqrt(3),
                                           warmup_time=GYRO_WARMUP_TIME))
    if realism.acc_calibration:
        model = replace(model, acc=replace(model.acc, scale=ACC_SCALE,
                                           misalignment=ACC_MISALIGNMENT))
    if realism.field_gradient:
        model = replace(model, hard_iron=HARD_IRON / np.sqrt(3) * rng.standard_normal(3))
    return model


def measured_lengths(geometry, realism: Realism, rng: np.random.Generator) -> tuple:
    """Upper-arm and forearm lengths as a tape measure gives them, m."""
    true = (geometry.upper_arm_length, geometry.forearm_length)
    if not realism.length_error:
        return true
    return tuple(float(v + LENGTH_ERROR_SD * rng.standard_normal()) for v in true)
