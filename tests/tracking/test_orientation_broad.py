"""Orientation on real data: two BROAD trials (Laidig et al. 2021) from ../shared/data/broad."""

import numpy as np
import numpy.testing as npt
import pytest
import scipy.io

from armtrack.tracking import orientation
from armtrack.validation.broad import broad_errors
from tests.conftest import shared

TRIALS = ["02_undisturbed_slow_rotation_B", "32_disturbed_attached_magnet_1cm"]


@pytest.mark.parametrize("trial", TRIALS)
def test_vqf_on_broad(trial):
    data = scipy.io.loadmat(shared("broad", f"{trial}.mat"), squeeze_me=True)
    fs = float(data["sampling_rate"])
    gyr, acc, mag = (np.ascontiguousarray(data[k]) for k in ("imu_gyr", "imu_acc", "imu_mag"))
    quat = orientation.estimate_orientation(gyr, acc, mag, fs, "vqf")
    errors = broad_errors(quat, data["opt_quat"], data["movement"].astype(bool))
    # published VQF figures are a few degrees; far below Madgwick's 4.96 deg average
    assert errors["total"] < 4.0 and errors["inclination"] < 2.0
    # BROAD's IMU delivers interval rates: fed as they are, armtrack is offline VQF itself
    import vqf

    interval = orientation.estimate_orientation(gyr, acc, mag, fs, "vqf", rate_timing="interval")
    package = vqf.offlineVQF(gyr, acc, mag, 1 / fs)["quat9D"]
    npt.assert_allclose(interval, package, rtol=1e-05, atol=1e-08)
    strap = orientation.estimate_orientation(gyr, acc, mag, fs, "strapdown")
    # pure integration has no inclination correction: clearly worse on a long trial
    assert broad_errors(strap, data["opt_quat"], data["movement"].astype(bool))["total"] > \
        errors["total"]
