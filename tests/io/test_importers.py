"""Importers on real files: Xsens MT Manager export and raw Xbus logs (../shared/data)."""

import numpy as np
import numpy.testing as npt
import pandas as pd

from armtrack.cli import main
from armtrack.core.rotations import to_rotation
from armtrack.io import bids
from armtrack.io.importers import read_mtmanager
from armtrack.tracking import orientation
from tests.conftest import shared


def test_mtmanager_export_reads_and_imports(tmp_path, capsys):
    path = shared("mtmanager", "MT_012005D6_009-001_00B421E6.txt")
    table, header = read_mtmanager(path)
    assert header["Update Rate"] == "100.0Hz" and "Acc_X" in table and "Mat[3][3]" in table
    assert len(table) == 2432 and table["UTC_Year"].isna().all()  # empty UTC columns
    assert main(["import", "mtmanager", str(path), "--out", str(tmp_path), "--points",
                 "forearm", "--subject", "02", "--task", "demo", "--arm", "left"]) == 0
    rec = bids.read_motion(bids.motion_path(tmp_path, "02", "demo", "imu"))
    assert rec.metadata["TrackedArm"] == "left"
    point = rec.points["forearm"]
    assert rec.sampling_frequency == 100.0
    npt.assert_allclose(point.acc[0], [0.102257, 4.888482, -8.5033], rtol=1e-05, atol=1e-08)
    # the matrix became a quaternion: it rotates the sensor's gravity reading to the vertical
    up = to_rotation(point.quat[:50]).apply(point.acc[:50]).mean(axis=0)
    npt.assert_allclose(up / np.linalg.norm(up), [0, 0, 1], rtol=1e-05, atol=0.02)
    # an existing recording is never overwritten
    capsys.readouterr()
    assert main(["import", "mtmanager", str(path), "--out", str(tmp_path), "--points",
                 "forearm", "--subject", "02", "--task", "demo"]) == 2
    assert "not overwritten" in capsys.readouterr().err


def test_xbus_decode_cli_columns(tmp_path):
    out = tmp_path / "packets.tsv"
    assert main(["xbus-decode", str(shared("xbus", "capture5", "output.bin")),
                 "--out", str(out)]) == 0
    table = pd.read_csv(out, sep="\t", na_values="n/a")
    assert list(table.columns[:15]) == [
        "packet_counter", "sample_time_fine", "acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y",
        "gyr_z", "mag_x", "mag_y", "mag_z", "quat_w", "quat_x", "quat_y", "quat_z"]
    assert len(table) == 100 and table.packet_counter.iloc[0] == 43798
    npt.assert_allclose(table.loc[1, ['mag_x', 'mag_y', 'mag_z']].astype(float), [0.06534180045127869, 0.19179955124855042, 0.15100254118442535], rtol=1e-05, atol=1e-06)
    quats = table[["quat_w", "quat_x", "quat_y", "quat_z"]].dropna().to_numpy()
    assert len(quats) > 50
    npt.assert_allclose(np.linalg.norm(quats, axis=1), 1, rtol=1e-05, atol=1e-05)


def test_vqf_on_the_mtmanager_export_agrees_with_the_device():
    """Our orientation of the real export against the device's own (inclination only)."""
    table, _ = read_mtmanager(shared("mtmanager", "MT_012005D6_009-001_00B421E6.txt"))
    # the export has no gyroscope: check the inclination from gravity alone
    acc = table[["Acc_X", "Acc_Y", "Acc_Z"]].to_numpy()
    q0 = orientation.initial_orientation(acc[:100])
    device_up = np.array([table[f"Mat[3][{c}]"].iloc[:100].mean() for c in (1, 2, 3)])
    ours_up = to_rotation(q0).inv().apply([0, 0, 1])
    assert np.degrees(np.arccos(np.clip(ours_up @ device_up / np.linalg.norm(device_up), -1,
                                        1))) < 2.0
