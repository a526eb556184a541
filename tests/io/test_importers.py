"""Importers on real files: Xsens MT Manager export and raw Xbus logs (../shared/data)."""

import json

import numpy as np
import numpy.testing as npt
import pandas as pd
import pytest

from armtrack.cli import main
from armtrack.core.errors import ArmtrackError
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


def test_the_start_check_reads_a_real_sensor_s_x_axis_as_its_device_does():
    """A real MTi at rest (the MT Manager export's first 2 s): the angle of its x axis from
    the downward vertical, from the accelerometer as the start check reads it, against the
    device's own orientation matrix (its x axis's vertical component, Mat[3][1]).  This
    sensor lies with its x axis horizontal, so tracking would warn that it is no hanging
    bone's."""
    from armtrack.tracking.calibration import start_window
    from armtrack.tracking.imu_checks import HANGING_LIMIT

    table, _ = read_mtmanager(shared("mtmanager", "MT_012005D6_009-001_00B421E6.txt"))
    acc = table[["Acc_X", "Acc_Y", "Acc_Z"]].to_numpy()[:200]
    window = start_window(np.zeros_like(acc), acc, 100.0)  # the export has no gyroscope
    device = np.arccos(-table["Mat[3][1]"].iloc[:200].mean())
    npt.assert_allclose(np.rad2deg(window.x_axis_from_down), np.rad2deg(device), atol=0.5)
    assert window.x_axis_from_down > HANGING_LIMIT


def _write_export(path, rows: int, seed: int, *, late_peak: float = 1.0) -> None:
    """An MT Manager-like export: ``//`` header, PacketCounter, empty UTC columns, Acc, Gyr,
    Mag, Quat, a trailing tab; the gyro's largest values only in rows 900-904."""
    rng = np.random.default_rng(seed)
    acc = rng.normal([0, 0, 9.81], 0.3, (rows, 3))
    gyr = rng.normal(0, 0.2, (rows, 3))
    gyr[900:905] *= late_peak
    mag = rng.normal([0.3, 0.0, -0.8], 0.01, (rows, 3))
    quat = rng.normal(0, 1, (rows, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    names = (["PacketCounter", "UTC_Year"] + [f"Acc_{a}" for a in "XYZ"]
             + [f"Gyr_{a}" for a in "XYZ"] + [f"Mag_{a}" for a in "XYZ"]
             + [f"Quat_q{k}" for k in range(4)])
    lines = ["// Start Time: Unknown", "// Update Rate: 100.0Hz", "\t".join(names) + "\t"]
    for i in range(rows):
        values = [f"{v:.6f}" for v in (*acc[i], *gyr[i], *mag[i], *quat[i])]
        lines.append("\t".join([f"{i:05d}", "", *values]) + "\t")
    path.write_text("\n".join(lines) + "\n")


def _tree(root):
    """The recording files under ``root`` (a new dataset's description, named after its
    folder, left out)."""
    return {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != "dataset_description.json"}


@pytest.fixture
def two_exports(tmp_path):
    files = [tmp_path / "upper.txt", tmp_path / "fore.txt"]
    _write_export(files[0], 1000, 1, late_peak=30.0)  # a magnitude only the last block has
    _write_export(files[1], 937, 2)  # stopped earlier: the recording is cut to it
    return files


def test_an_export_imported_in_blocks_equals_the_whole_file_import(two_exports, tmp_path,
                                                                     monkeypatch):
    from armtrack.io import importers

    whole = tmp_path / "whole"  # independent: the tables read whole, written in one go
    tables = [importers.read_mtmanager(path)[0] for path in two_exports]
    points = {name: importers._cut(importers.mtmanager_point(table, name, path), 937)
              for table, name, path in zip(tables, ["upper_arm", "forearm"], two_exports,
                                           strict=True)}
    bids.write_motion(bids.motion_path(whole, "01", "walk", "imu"), bids.Recording(
        sampling_frequency=100.0, points=points, task="walk", tracking_system="imu",
        metadata={"Manufacturer": "Xsens", "SoftwareVersions": "MT Manager export",
                  "TrackedPointsCount": 2}), units={"MAGN": "a.u."})
    for read_rows in (10**6, 97):  # one block; many, ending mid-block
        monkeypatch.setattr(importers, "READ_ROWS", read_rows)
        out = tmp_path / f"blocks{read_rows}"
        importers.import_mtmanager(two_exports, out, subject="01", task="walk")
        assert _tree(out) == _tree(whole)
    rec = bids.read_motion(bids.motion_path(out, "01", "walk", "imu"))
    assert rec.n_samples == 937 and rec.duration == pytest.approx(9.37)
    table = tables[0]
    npt.assert_allclose(rec.points["upper_arm"].gyr[895:910],
                        table[["Gyr_X", "Gyr_Y", "Gyr_Z"]].to_numpy()[895:910], rtol=0,
                        atol=1e-9)


def test_an_import_that_fails_leaves_no_recording(two_exports, tmp_path, monkeypatch):
    from armtrack.io import importers

    original, calls = importers.mtmanager_point, []

    def fails_while_writing(table, name, path):
        calls.append(name)
        if len(calls) > 12:  # the first pass took 2 x 5 blocks of 200 rows: now writing
            raise ArmtrackError(path, "broken row")
        return original(table, name, path)

    monkeypatch.setattr(importers, "READ_ROWS", 200)
    monkeypatch.setattr(importers, "mtmanager_point", fails_while_writing)
    with pytest.raises(ArmtrackError, match="broken row"):
        importers.import_mtmanager(two_exports, tmp_path / "out", subject="01", task="walk")
    assert not [p for p in (tmp_path / "out").rglob("*") if p.is_file()]


def test_the_exports_row_count_matches_the_parsed_table(two_exports, tmp_path):
    from armtrack.io.importers import export_rows, read_mtmanager

    # a blank line after the header, with Unix and with Windows line ends
    lines = two_exports[1].read_text().splitlines()
    spaced = []
    for name, end in (("unix.txt", "\n"), ("windows.txt", "\r\n")):
        spaced.append(tmp_path / name)
        spaced[-1].write_bytes(end.join(lines[:2] + [""] + lines[2:]).encode() + end.encode())
    for path in (*two_exports, *spaced):
        table, header = read_mtmanager(path)
        assert export_rows(path) == len(table) == (1000 if path == two_exports[0] else 937)
        assert header["Update Rate"] == "100.0Hz" and "Acc_X" in table


@pytest.mark.parametrize("content, message", [
    (b"", "no data table after the // header"),
    (b"// Update Rate: 100.0Hz\n", "no data table after the // header"),
    (b"// Update Rate: 100.0Hz\nAcc_X\tAcc_Y\tAcc_Z\n", "no rows in the table"),
    (b"// Update Rate: 100.0Hz\nAcc_X\tAcc_Y\tAcc_Z\n1\t2\t3\n7\t8\t9\t10\t11\n",
     "cannot parse the table"),
    (b"\x00\x01garbage\xff\n\x10\x20", "no Update Rate in the header"),
])
def test_a_bad_export_is_refused_in_one_line_and_nothing_is_written(tmp_path, capsys,
                                                                    content, message):
    path = tmp_path / "export.txt"
    path.write_bytes(content)
    out = tmp_path / "out"
    assert main(["import", "mtmanager", str(path), "--out", str(out), "--subject", "01",
                 "--task", "t"]) == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1 and str(path) in error
    assert not out.exists()


def test_a_labs_c3d_imports_as_an_optical_recording(tmp_path, capsys):
    """The racing capture (a lab's C3D, ezc3d-readable): every marker kept, the same values
    (within 1e-9 m) and unseen frames as n/a, its rate, the arm."""
    import ezc3d

    from armtrack.io.markers import read_markers

    c3d = shared("human-motion", "kinematics_racing_full.c3d")
    code = main(["import", "markers", str(c3d), "--out", str(tmp_path), "--subject", "07",
                 "--task", "racing", "--arm", "right"])
    out = capsys.readouterr().out
    assert code == 0 and "imported 46 markers, 10.00 s at 69.9926 Hz" in out
    path = bids.motion_path(tmp_path, "07", "racing", "optical")
    back = read_markers(path)
    theirs = ezc3d.c3d(str(c3d))
    labels = [label.strip() for label in theirs["parameters"]["POINT"]["LABELS"]["value"]]
    unit = theirs["parameters"]["POINT"]["UNITS"]["value"][0].strip()
    assert unit == "m"  # the capture's own unit (others write mm)
    points = theirs["data"]["points"][:3]  # (3, markers, frames)
    unseen = theirs["data"]["meta_points"]["residuals"][0] < 0
    assert back.labels == labels and back.n_frames == points.shape[2]
    npt.assert_allclose(back.sampling_frequency, 69.99261474609375, rtol=0, atol=1e-9)
    for k, label in enumerate(labels):
        expected = np.where(unseen[k][:, None], np.nan, points[:, k].T)
        npt.assert_allclose(back.positions[label], expected, rtol=0, atol=1e-9)
    meta = json.loads(bids.sidecar_paths(path)[1].read_text())
    assert meta["TrackedArm"] == "right" and meta["TrackingSystemName"] == "optical"


@pytest.mark.parametrize("kind", ["trc", "coda"])
def test_trc_and_coda_exports_import_with_their_gaps(kind, tmp_path):
    from armtrack.io import markers
    from armtrack.io.importers import import_markers

    t = np.arange(300) / 100.0
    table = markers.MarkerTable(100.0, {"WRIST": np.column_stack([np.sin(t), t, 0 * t]),
                                        "ELB": np.column_stack([t, np.cos(t), 1 + 0 * t])})
    table.positions["ELB"][40:60] = np.nan
    source = (markers.write_trc(tmp_path / "lab.trc", table) if kind == "trc" else
              tmp_path / "lab.tsv")
    if kind == "coda":
        frame = pd.DataFrame({"time": t})
        for label, values in table.positions.items():
            for a, axis in enumerate("xyz"):
                frame[f"{label}_{axis}"] = values[:, a] * 1000.0
        frame.to_csv(source, sep="\t", index=False, na_rep="")
    path = import_markers(source, tmp_path / "ds", task="reaching")
    back = markers.read_markers(path)
    assert back.labels == ["WRIST", "ELB"]
    npt.assert_allclose(back.sampling_frequency, 100.0, rtol=1e-6)
    for label, values in table.positions.items():
        npt.assert_allclose(back.positions[label], values, rtol=0, atol=1e-6)
    assert np.isnan(back.positions["ELB"][40:60]).all()


def test_a_bad_optical_file_is_refused_in_one_line_and_nothing_is_replaced(tmp_path, capsys):
    (tmp_path / "notes.c3d").write_bytes(b"not a c3d" * 100)
    assert main(["import", "markers", str(tmp_path / "notes.c3d"), "--out",
                 str(tmp_path / "ds")]) == 2
    err = capsys.readouterr().err
    assert "notes.c3d: cannot read C3D" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "ds").exists()
    # an existing recording is kept as it was
    from armtrack.io import markers

    table = markers.MarkerTable(50.0, {"M": np.ones((100, 3))})
    trc = markers.write_trc(tmp_path / "one.trc", table)
    assert main(["import", "markers", str(trc), "--out", str(tmp_path / "ds")]) == 0
    written = bids.motion_path(tmp_path / "ds", "01", "imported", "optical")
    before = written.read_bytes()
    capsys.readouterr()
    assert main(["import", "markers", str(trc), "--out", str(tmp_path / "ds")]) == 2
    assert "exists already; not overwritten" in capsys.readouterr().err
    assert written.read_bytes() == before
