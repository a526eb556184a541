"""Optical marker readers and writers (armtrack.io.markers): C3D through ezc3d, TRC, CODA TSV."""


import ezc3d
import numpy as np
import numpy.testing as npt
import pandas as pd
import pytest

from armtrack.core.errors import ArmtrackError
from armtrack.io import markers


def _table(rate=120.0, n=240):
    t = np.arange(n) / rate
    return markers.MarkerTable(rate, {
        "WRIST": np.column_stack([np.sin(t), np.cos(t), t]) * 0.1,
        "ELB": np.column_stack([t, 2 * t, -t]) * 0.05,
    }, "memory")



def test_c3d_round_trip_with_ezc3d_in_mm(tmp_path):
    table = _table()
    table.positions["ELB"][10:20] = np.nan
    path = tmp_path / "trial.c3d"
    # written by ezc3d itself, in millimetres, at 120 Hz
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [120.0]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ("WRIST", "ELB")
    c3d.add_parameter("POINT", "UNITS", "mm")
    points = np.ones((4, 2, 240))
    points[:3, 0] = table.positions["WRIST"].T * 1000
    points[:3, 1] = table.positions["ELB"].T * 1000
    c3d["data"]["points"] = points
    c3d.write(str(path))
    back = markers.read_markers(path)
    assert back.sampling_frequency == 120.0 and back.labels == ["WRIST", "ELB"]
    npt.assert_allclose(back.marker('WRIST'), table.positions['WRIST'], rtol=1e-05, atol=1e-06)
    assert np.isnan(back.marker("ELB")[10:20]).all()
    # and our writer produces what ezc3d reads back the same way
    ours = markers.write_c3d(tmp_path / "ours.c3d", back)
    again = markers.read_c3d(ours)
    npt.assert_allclose(np.nan_to_num(again.marker('ELB')), np.nan_to_num(back.marker('ELB')), rtol=1e-05, atol=1e-06)


def _coda_file(table, folder):
    """A CODA-style export of ``table`` (time, then <marker>_x/_y/_z in mm)."""
    frame = pd.DataFrame({"time": table.time})
    for label, p in table.positions.items():
        for k, a in enumerate("xyz"):
            frame[f"{label}_{a}"] = p[:, k] * 1000
    path = folder / "coda.tsv"
    frame.to_csv(path, sep="\t", index=False, na_rep="")
    return path


def test_trc_and_coda_tsv_readers(tmp_path):
    table = _table(rate=100.0)
    table.positions["WRIST"][5] = np.nan
    trc = markers.write_trc(tmp_path / "trial.trc", table, unit="mm")
    back = markers.read_markers(trc)
    assert back.sampling_frequency == 100.0
    npt.assert_allclose(np.nan_to_num(back.marker('WRIST')), np.nan_to_num(table.positions['WRIST']), rtol=1e-05, atol=1e-06)
    coda = markers.read_markers(_coda_file(table, tmp_path))
    npt.assert_allclose(coda.sampling_frequency, 100.0, rtol=1e-05, atol=1e-08)
    npt.assert_allclose(coda.marker('ELB'), table.positions['ELB'], rtol=1e-05, atol=1e-08)
    with pytest.raises(ArmtrackError, match="no marker 'HAND'"):
        coda.marker("HAND")



def test_trc_with_a_non_numeric_cell_names_file_and_row(tmp_path):
    path = markers.write_trc(tmp_path / "trial.trc", _table(rate=100.0), unit="mm")
    lines = path.read_text().splitlines()
    cells = lines[7].split("\t")
    cells[3] = "oops"
    lines[7] = "\t".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ArmtrackError, match=r"trial\.trc: non-numeric value 'oops' at data row 3"):
        markers.read_markers(path)


def _three_markers(rate=100.0, n=240):
    table = _table(rate, n)
    t = np.arange(n) / rate
    table.positions["SHO"] = np.column_stack([np.cos(t), t, np.sin(t)]) * 0.2
    # the kept marker occluded in frames where the others are seen: those frames stay
    table.positions["WRIST"][30:40] = np.nan
    return table


def _written(kind, table, folder):
    from armtrack.io import bids

    if kind == "c3d":
        return markers.write_c3d(folder / "trial.c3d", table)
    if kind == "trc":
        return markers.write_trc(folder / "trial.trc", table, unit="mm")
    if kind == "coda":
        return _coda_file(table, folder)
    recording = bids.Recording(table.sampling_frequency, {
        label: bids.TrackedPoint(label, pos=p) for label, p in table.positions.items()})
    return bids.write_motion(folder / "sub-01_task-x_tracksys-optical_motion.tsv", recording)


@pytest.mark.parametrize("kind", ["c3d", "trc", "coda", "motion"])
def test_reading_some_labels_keeps_those_markers_as_read_whole(kind, tmp_path):
    path = _written(kind, _three_markers(), tmp_path)
    whole = markers.read_markers(path)
    some = markers.read_markers(path, {"WRIST", "SHO", "ABSENT"})
    assert sorted(some.labels) == ["SHO", "WRIST"] and len(whole.labels) == 3
    assert some.sampling_frequency == whole.sampling_frequency
    for label in some.labels:
        npt.assert_array_equal(some.marker(label), whole.marker(label), err_msg=label)
    assert np.isnan(some.marker("WRIST")[30:40]).all() and some.n_frames == 240


@pytest.mark.parametrize("counted", ["exactly", "too few"])
def test_motion_markers_read_in_chunks_equal_one_read(counted, tmp_path, monkeypatch, capsys):
    from armtrack.io import bids

    path = _written("motion", _three_markers(), tmp_path)
    whole = markers.from_recording(bids.read_motion(path))
    monkeypatch.setattr(markers, "READ_ROWS", 70)  # 240 frames: four chunks, the last short
    if counted == "too few":  # the arrays made at the counted length grow when it is short
        monkeypatch.setattr(bids, "count_rows", lambda _: 100)
    chunked = markers.read_markers(path, progress=True)
    assert chunked.labels == whole.labels
    for label in whole.labels:
        npt.assert_array_equal(chunked.marker(label), whole.marker(label), err_msg=label)
    assert "reading markers" in capsys.readouterr().err  # the progress bar of a long file
