"""A device's own increments over each sample period (Xsens DeltaQ and DeltaV).

An MTi integrates its gyroscope and accelerometer at an internal rate far above its output
rate (strapdown integration, SDI) and can report, per output sample, the orientation change
and the velocity change over the period ending there (Xsens MTi Family Reference Manual,
"Strapdown integration"; MTData2 items 0x8030 DeltaQ and 0x4010 DeltaV).  Here the increments
are the exact ones of the simulated motion, with the same sensor errors as the sampled rate
and specific force of the same row: the device integrates the same sensor, only the timing
differs.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from armtrack.core.rotations import from_rotation


def orientation_increments(sensor_rotation: np.ndarray, gyro_error: np.ndarray,
                           fs: float) -> np.ndarray:
    """DeltaQ: ``start_from_end`` of each sample period, quaternions (N, 4) (w, x, y, z).

    Parameters
    ----------
    sensor_rotation : ndarray (N, 3, 3)
        ``world_from_sensor`` at the sample times.
    gyro_error : ndarray (N, 3)
        The rate error of each row (bias, noise, scale), rad/s, sensor frame: applied over the
        period as a constant rate.
    fs : float
        Output rate, Hz.

    Returns
    -------
    ndarray (N, 4)
        Row 0 is the identity (the period before the first sample is the still start).
    """
    rotation = Rotation.from_matrix(sensor_rotation)
    step = rotation[:-1].inv() * rotation[1:]
    true = Rotation.concatenate([Rotation.identity(), step])
    return from_rotation(true * Rotation.from_rotvec(np.asarray(gyro_error) / fs))


def velocity_increments(period_mean_force: np.ndarray, acc_error: np.ndarray,
                        fs: float) -> np.ndarray:
    """DeltaV: the specific force integrated over each sample period, m/s (N, 3), sensor
    frame, from its mean over the period (m/s^2) and the row's accelerometer error."""
    return (np.asarray(period_mean_force) + np.asarray(acc_error)) / fs
