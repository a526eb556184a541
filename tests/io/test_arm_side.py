"""Which arm a recording describes (armtrack.io.arm_side): sidecar, participants.tsv, none."""

import json
import warnings

import numpy as np
import numpy.testing as npt
import pandas as pd
import pytest

from armtrack.core.errors import ArmtrackError, ArmtrackWarning
from armtrack.io import arm_side, bids


def _dataset(tmp_path, participants_arm=None, sidecar_arm=None):
    n = 10
    points = {"upper_arm": bids.TrackedPoint("upper_arm", acc=np.ones((n, 3)),
                                             gyr=np.zeros((n, 3)))}
    metadata = {} if sidecar_arm is None else {arm_side.SIDE_FIELD: sidecar_arm}
    recording = bids.Recording(25.0, points, task="reaching", metadata=metadata)
    path = bids.motion_path(tmp_path, "01", "reaching", "imu")
    bids.write_motion(path, recording)
    table = pd.DataFrame({"upper_arm_length": [0.3], "forearm_length": [0.26]}, index=["01"])
    if participants_arm is not None:
        table[arm_side.SIDE_COLUMN] = [participants_arm]
    bids.write_participants(tmp_path, table)
    return bids.read_motion(path)


@pytest.mark.parametrize("participants_arm, sidecar_arm, expected", [
    ("left", None, "left"),
    ("R", None, "right"),
    (None, "Left", "left"),
    ("right", "left", "left"),   # the recording's own sidecar is the more specific
])
def test_side_named_by_sidecar_or_participants(tmp_path, participants_arm, sidecar_arm,
                                               expected):
    recording = _dataset(tmp_path, participants_arm, sidecar_arm)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert arm_side.side_of(recording) == expected
    assert arm_side.side_of(recording, "right") == "right"  # given wins


def test_no_side_warns_and_is_right(tmp_path):
    recording = _dataset(tmp_path)
    with pytest.warns(ArmtrackWarning, match="no arm named.*right arm"):
        assert arm_side.side_of(recording) == "right"


@pytest.mark.parametrize("where", ["participants", "sidecar"])
def test_a_side_that_is_no_side_names_the_file(tmp_path, where):
    recording = _dataset(tmp_path, *(("both", None) if where == "participants"
                                     else (None, "both")))
    expected = "participants.tsv" if where == "participants" else "_motion.json"
    with pytest.raises(ArmtrackError, match=f"{expected}.*'both' is neither left nor right"):
        arm_side.side_of(recording)


def test_written_sidecar_keeps_the_side(tmp_path):
    recording = _dataset(tmp_path, sidecar_arm="left")
    meta = json.loads(bids.sidecar_paths(recording.path)[1].read_text())
    assert meta[arm_side.SIDE_FIELD] == "left"


def test_mirrored_recording_twice_is_the_recording():
    rng = np.random.default_rng(0)
    n = 20
    quat = rng.standard_normal((n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    point = bids.TrackedPoint("forearm", acc=rng.standard_normal((n, 3)),
                              gyr=rng.standard_normal((n, 3)), mag=rng.standard_normal((n, 3)),
                              delta_q=quat, delta_v=rng.standard_normal((n, 3)))
    recording = bids.Recording(25.0, {"forearm": point})
    once = arm_side.mirror_recording(recording)
    npt.assert_array_equal(once.points["forearm"].acc[:, 1], -point.acc[:, 1])
    npt.assert_array_equal(once.points["forearm"].gyr[:, [0, 2]], -point.gyr[:, [0, 2]])
    twice = arm_side.mirror_recording(once)
    for kind in ("acc", "gyr", "mag", "delta_q", "delta_v"):
        npt.assert_array_equal(getattr(twice.points["forearm"], kind), getattr(point, kind))
