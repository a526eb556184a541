"""IMU measurement synthesis and error model.

Ideal signals in the sensor frame: specific force ``R^T (a + (0, 0, 9.81))`` (reads +9.81 on
the up axis at rest), body angular rate ``R^T omega``, and the Earth field ``R^T m`` with an
optional hard-iron offset and soft-iron matrix.  Errors, in the order a sensor applies them:
scale and misalignment ``(I + S + M)``, constant bias, bias random walk, white noise,
saturation at the range, then quantisation to the ADC step.

Defaults are MT9B-like (the paper's sensor, approximate data-sheet figures): accelerometer
+-2 g, gyroscope +-900 deg/s, magnetometer +-750 mGauss, 16-bit outputs.  ``noise`` scales
every stochastic error (noise densities, biases, random walks, scale and misalignment).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from armtrack.io.units import STANDARD_GRAVITY

from .arm import GRAVITY


@dataclass
class ChannelErrors:
    """Error parameters of one triad (accelerometer, gyroscope or magnetometer).

    Attributes
    ----------
    noise_density : float
        White noise, unit/sqrt(Hz); the per-sample S.D. is ``noise_density * sqrt(fs / 2)``.
    bias : float
        S.D. of the constant per-axis bias, unit.
    bias_random_walk : float
        unit/sqrt(s).
    scale : float
        S.D. of the per-axis scale-factor error (fraction).
    misalignment : float
        S.D. of the axis misalignment, rad.
    measurement_range : float
        Output saturates at +- this, unit.
    resolution : float
        Quantisation step, unit (0 for none).
    warmup_drift : float
        S.D. per axis of the bias change while the sensor warms up, unit.
    warmup_time : float
        Time constant of that change, s.
    """

    noise_density: float
    bias: float
    bias_random_walk: float
    scale: float
    misalignment: float
    measurement_range: float
    resolution: float
    warmup_drift: float = 0.0
    warmup_time: float = 120.0


def _mt9b_acc() -> ChannelErrors:
    return ChannelErrors(noise_density=0.01, bias=0.02, bias_random_walk=2e-4, scale=0.003,
                         misalignment=np.deg2rad(0.1), measurement_range=2 * STANDARD_GRAVITY,
                         resolution=4 * STANDARD_GRAVITY / 2**16)


def _mt9b_gyr() -> ChannelErrors:
    return ChannelErrors(noise_density=np.deg2rad(0.05), bias=np.deg2rad(0.5),
                         bias_random_walk=np.deg2rad(0.005), scale=0.003,
                         misalignment=np.deg2rad(0.1), measurement_range=np.deg2rad(900),
                         resolution=np.deg2rad(1800) / 2**16)


def _mt9b_mag() -> ChannelErrors:
    return ChannelErrors(noise_density=0.05, bias=0.0, bias_random_walk=0.0, scale=0.003,
                         misalignment=np.deg2rad(0.1), measurement_range=75.0,
                         resolution=150.0 / 2**16)


@dataclass
class ImuErrorModel:
    """Errors of one IMU; ``noise`` scales every stochastic term (0 gives an ideal sensor).

    Attributes
    ----------
    acc, gyr, mag : ChannelErrors
        Accelerometer (m/s^2), gyroscope (rad/s) and magnetometer (uT) errors.
    noise : float
        Multiplier of all stochastic errors.
    hard_iron : ndarray, shape (3,)
        Constant field offset in the sensor frame, uT.
    soft_iron : ndarray, shape (3, 3)
        Field distortion matrix in the sensor frame (identity = none).
    """

    acc: ChannelErrors = field(default_factory=_mt9b_acc)
    gyr: ChannelErrors = field(default_factory=_mt9b_gyr)
    mag: ChannelErrors = field(default_factory=_mt9b_mag)
    noise: float = 1.0
    hard_iron: np.ndarray = field(default_factory=lambda: np.zeros(3))
    soft_iron: np.ndarray = field(default_factory=lambda: np.eye(3))

    @classmethod
    def wide_range(cls, noise: float = 1.0) -> ImuErrorModel:
        """The MT9B's errors with a current IMU's ranges (+-16 g, +-2000 deg/s, as an Xsens
        MTw Awinda): fast movements (wheelchair racing reaches 1000 deg/s and 3 g) saturate
        the MT9B's +-2 g and +-900 deg/s."""
        acc, gyr = _mt9b_acc(), _mt9b_gyr()
        acc = replace(acc, measurement_range=16 * STANDARD_GRAVITY,
                      resolution=32 * STANDARD_GRAVITY / 2**16)
        gyr = replace(gyr, measurement_range=np.deg2rad(2000.0),
                      resolution=np.deg2rad(4000.0) / 2**16)
        return cls(acc=acc, gyr=gyr, noise=noise)

    def describe(self) -> dict:
        """Plain-data description (for the ground-truth sidecar)."""
        return {"acc": asdict(self.acc), "gyr": asdict(self.gyr), "mag": asdict(self.mag),
                "noise": self.noise, "hard_iron": np.asarray(self.hard_iron).tolist(),
                "soft_iron": np.asarray(self.soft_iron).tolist()}


def earth_field(strength: float = 50.0, inclination_deg: float = 64.0) -> np.ndarray:
    """Earth magnetic field in ENU, uT: north and down components (declination ignored)."""
    inc = np.deg2rad(inclination_deg)
    return strength * np.array([0.0, np.cos(inc), -np.sin(inc)])


def ideal_imu(rotation: np.ndarray, angular_velocity: np.ndarray, acceleration: np.ndarray,
              field_world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Error-free IMU signals in the sensor frame.

    Parameters
    ----------
    rotation : ndarray (N, 3, 3)
        ``world_from_sensor``.
    angular_velocity : ndarray (N, 3)
        World frame, rad/s.
    acceleration : ndarray (N, 3)
        Kinematic acceleration of the sensor, world frame, m/s^2.
    field_world : ndarray (3,) or (N, 3)
        Magnetic field, world frame, uT (per sample where it varies in space).

    Returns
    -------
    acc, gyr, mag : ndarray (N, 3)
        Specific force m/s^2, body rate rad/s, field uT, all in the sensor frame.
    """
    rt = np.transpose(rotation, (0, 2, 1))
    specific_force = acceleration + np.array([0.0, 0.0, GRAVITY])
    acc = np.einsum("nij,nj->ni", rt, specific_force)
    gyr = np.einsum("nij,nj->ni", rt, angular_velocity)
    field_world = np.asarray(field_world, dtype=float)
    mag = (np.einsum("nij,j->ni", rt, field_world) if field_world.ndim == 1
           else np.einsum("nij,nj->ni", rt, field_world))
    return acc, gyr, mag


def _corrupt(ideal: np.ndarray, errors: ChannelErrors, noise: float, fs: float,
             rng: np.random.Generator) -> np.ndarray:
    n = len(ideal)
    scale = np.diag(1.0 + noise * errors.scale * rng.standard_normal(3))
    skew = noise * errors.misalignment * rng.standard_normal((3, 3))
    np.fill_diagonal(skew, 0.0)
    out = ideal @ (scale + skew).T
    out = out + noise * errors.bias * rng.standard_normal(3)
    steps = noise * errors.bias_random_walk * np.sqrt(1.0 / fs) * rng.standard_normal((n, 3))
    out = out + np.cumsum(steps, axis=0)
    if errors.warmup_drift:
        settle = 1.0 - np.exp(-np.arange(n) / fs / errors.warmup_time)
        out = out + settle[:, None] * (noise * errors.warmup_drift * rng.standard_normal(3))
    out = out + noise * errors.noise_density * np.sqrt(fs / 2.0) * rng.standard_normal((n, 3))
    out = np.clip(out, -errors.measurement_range, errors.measurement_range)
    if errors.resolution > 0:
        out = np.round(out / errors.resolution) * errors.resolution
    return out


def measured_imu(acc: np.ndarray, gyr: np.ndarray, mag: np.ndarray, model: ImuErrorModel,
                 fs: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Apply the error model to ideal signals sampled at ``fs`` Hz; arrays (N, 3) each."""
    mag = mag @ np.asarray(model.soft_iron).T + np.asarray(model.hard_iron)
    return (_corrupt(acc, model.acc, model.noise, fs, rng),
            _corrupt(gyr, model.gyr, model.noise, fs, rng),
            _corrupt(mag, model.mag, model.noise, fs, rng))
