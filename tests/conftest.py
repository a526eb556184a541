"""Shared fixtures: simulated sessions and the path of the real data in ../shared/data."""

import warnings
from pathlib import Path

import pytest

from armtrack.simulate import ArmGeometry, SensorMount, simulate_task

SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
GEOMETRY = ArmGeometry(upper_arm_length=0.30, forearm_length=0.26,
                       upper_arm_sensor=SensorMount(0.02, 0.045, roll=0.9),
                       forearm_sensor=SensorMount(0.02, 0.03, roll=-1.7), facing=0.6)


def device_signals(task: str, fs: float, seed: int, duration: float) -> dict:
    """(acc, gyr, mag) per IMU of a simulated session, to stream from virtual devices."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = simulate_task(task, fs=fs, seed=seed, optical=False, duration=duration)
    return {p: (s.imu.points[p].acc, s.imu.points[p].gyr, s.imu.points[p].mag)
            for p in ("upper_arm", "forearm")}


def shared(*parts) -> Path:
    """Path under ../shared/data, skipping the test when it is absent (a user's clone)."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"real data not available: {path} (only beside the team's checkout)")
    return path


@pytest.fixture(scope="session")
def sessions():
    """Cache of simulated sessions keyed by (task, fs, noise, seed)."""
    cache = {}

    def get(task, fs=25.0, noise=1.0, seed=7, duration=None, optical=False):
        key = (task, fs, noise, seed, duration, optical)
        if key not in cache:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cache[key] = simulate_task(task, GEOMETRY, fs=fs, noise=noise, seed=seed,
                                           duration=duration, optical=optical)
        return cache[key]

    return get
