"""Optical marker readers and writers (armtrack.io.markers): C3D (checked against ezc3d, an
independent reader), TRC, CODA TSV."""

import warnings

import ezc3d
import numpy as np
import numpy.testing as npt
import pandas as pd
import pytest

from armtrack.core.errors import ArmtrackError
from armtrack.io import markers
from tests.conftest import shared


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


def _ezc3d_positions(path):
    """Positions (m) by label as ezc3d, an independent reader, gives them: residual < 0 =
    NaN."""
    c3d = ezc3d.c3d(str(path))
    point = c3d["parameters"]["POINT"]
    factor = {"m": 1.0, "mm": 1e-3}[point["UNITS"]["value"][0].strip()]
    data = np.array(c3d["data"]["points"][:3], dtype=float) * factor
    data[:, c3d["data"]["meta_points"]["residuals"][0] < 0] = np.nan
    labels = [label.strip() for label in point["LABELS"]["value"]]
    return {label: data[:, k].T for k, label in enumerate(labels)}


@pytest.mark.parametrize("rows", [64, 700, 100_000])
def test_real_c3d_in_blocks_as_ezc3d_reads_it(rows):
    """A real C3D (46 markers, metres, occlusions), a block of ``rows`` frames at a time."""
    path = shared("human-motion", "kinematics_racing_full.c3d")
    expected = _ezc3d_positions(path)
    blocks = list(markers.iter_c3d(path, rows))
    assert [b.n_frames for b in blocks][:-1] == [rows] * (len(blocks) - 1)
    assert blocks[0].labels == list(expected)
    for label, positions in expected.items():
        found = np.concatenate([b.positions[label] for b in blocks])
        npt.assert_array_equal(found, positions, err_msg=label)
    assert sum(np.isnan(p).any(axis=1).sum() for p in expected.values()) > 100


def test_c3d_of_more_than_65535_frames_keeps_every_frame(tmp_path):
    """The header's frame words stop at 65535: the count comes from the parameters (written
    as TRIAL:ACTUAL_END_FIELD), and the end of the file's padding is not read as frames."""
    n = 70_000
    t = np.arange(n) / 200.0
    table = markers.MarkerTable(200.0, {"M": np.column_stack([t, np.sin(t), -t]) * 0.1})
    table.positions["M"][66_000:66_100] = np.nan
    path = markers.write_c3d(tmp_path / "long.c3d", table)
    assert markers.c3d_frame_count(path) == (n, 200.0)
    npt.assert_allclose(markers.marker_duration(path), n / 200.0, rtol=1e-12)
    back = markers.read_c3d(path, labels={"M"})
    assert back.n_frames == n
    npt.assert_allclose(back.marker("M"), table.positions["M"], rtol=1e-6, atol=1e-7)
    assert np.isnan(back.marker("M")[66_000:66_100]).all()


def test_c3d_of_scaled_integers_as_ezc3d_reads_it(tmp_path):
    """Integer C3D data (POINT:SCALE > 0: 16-bit words times the scale), written by the
    ``c3d`` package's writer, some frames unseen."""
    import c3d

    rng = np.random.default_rng(3)
    positions = np.round(rng.normal(scale=300.0, size=(300, 2, 3)), 1)
    writer = c3d.Writer(point_rate=100.0, point_scale=0.1)
    writer.set_point_labels(["A", "B"])
    frames = []
    for k, frame in enumerate(positions):
        values = np.zeros((2, 5), np.float32)
        values[:, :3] = frame
        values[1, 3] = -1.0 if k % 25 == 0 else 0.0
        frames.append((values, np.zeros((0, 0))))
    writer.add_frames(frames)
    path = tmp_path / "integers.c3d"
    with open(path, "wb") as handle, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no analog data found"
        writer.write(handle)
    expected = _ezc3d_positions(path)
    back = markers.read_c3d(path)
    for label in ("A", "B"):
        npt.assert_array_equal(back.marker(label), expected[label], err_msg=label)
    assert np.isnan(back.marker("B")).any(axis=1).sum() == 12


def test_truncated_or_foreign_c3d_is_one_line_naming_the_file(tmp_path):
    path = markers.write_c3d(tmp_path / "trial.c3d", _table())
    data = path.read_bytes()
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(data[:len(data) - 2048])
    with pytest.raises(ArmtrackError, match=r"cut\.c3d: truncated C3D: \d+ of 240 frames"):
        markers.read_c3d(cut)
    foreign = tmp_path / "notes.c3d"
    foreign.write_text("not a c3d file\n" * 100)
    with pytest.raises(ArmtrackError, match=r"notes\.c3d: cannot read C3D"):
        markers.read_markers(foreign)


@pytest.mark.parametrize("kind", ["c3d", "trc", "coda", "motion"])
def test_markers_in_blocks_join_to_the_file_read_at_once(kind, tmp_path):
    """Blocks of 37 frames (240 frames: six full blocks and a short one) give the frames
    one block of the whole file gives, occlusions across the blocks' ends included."""
    path = _written(kind, _three_markers(), tmp_path)
    whole = next(markers.iter_markers(path, 100_000))
    blocks = list(markers.iter_markers(path, 37, {"WRIST", "SHO"}))
    assert [b.n_frames for b in blocks] == [37] * 6 + [18]
    assert {b.sampling_frequency for b in blocks} == {whole.sampling_frequency}
    for label in ("WRIST", "SHO"):
        joined = np.concatenate([b.marker(label) for b in blocks])
        npt.assert_array_equal(joined, whole.marker(label), err_msg=label)


@pytest.mark.parametrize("frames", [240, 241])
def test_coda_rate_is_the_median_step_of_the_whole_time_column(frames, tmp_path):
    """The median of the steps from their counts, read in blocks, equals numpy's median of
    every step (odd and even counts; a clock whose steps jitter in the last digits)."""
    rng = np.random.default_rng(frames)
    table = _table(rate=100.0, n=frames)
    path = _coda_file(table, tmp_path)
    frame = pd.read_csv(path, sep="\t")
    frame["time"] = np.round(frame["time"] + rng.integers(-2, 3, frames) * 1e-6, 6)
    frame.to_csv(path, sep="\t", index=False)
    expected = 1.0 / np.median(np.diff(pd.read_csv(path, sep="\t")["time"].to_numpy()))
    rates = {b.sampling_frequency for b in markers.iter_coda_tsv(path, 50)}
    assert rates == {expected}


def test_trc_error_names_the_data_row_in_a_later_block(tmp_path):
    path = markers.write_trc(tmp_path / "trial.trc", _table(rate=100.0), unit="mm")
    lines = path.read_text().splitlines()
    cells = lines[5 + 99].split("\t")  # data row 100
    cells[2] = "oops"
    lines[5 + 99] = "\t".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ArmtrackError, match=r"trial\.trc: non-numeric value 'oops' at data "
                       r"row 100"):
        list(markers.iter_trc(path, 37))


def test_durations_known_without_reading_the_frames(tmp_path):
    """What the CLI decides windows by: a TRC header's NumFrames / DataRate exactly, a CODA
    export's estimated from its first rows and its size, a C3D's parameters exactly."""
    n = 50_000
    t = np.arange(n) / 200.0
    table = markers.MarkerTable(200.0, {"A": np.column_stack([t, -t, 2 * t]) * 0.01,
                                        "B": np.column_stack([np.sin(t)] * 3)})
    trc = markers.write_trc(tmp_path / "trial.trc", table)
    npt.assert_allclose(markers.marker_duration(trc), 250.0, rtol=1e-12)
    npt.assert_allclose(markers.marker_duration(_coda_file(table, tmp_path)), 250.0, rtol=0.1)
    c3d = markers.write_c3d(tmp_path / "trial.c3d", table)
    npt.assert_allclose(markers.marker_duration(c3d), 250.0, rtol=1e-12)
    assert markers.marker_duration(tmp_path / "absent.trc") is None
    # the frames, for a progress bar: exact but for the CODA export's estimate
    motion = _written("motion", table, tmp_path)
    assert [markers.marker_frame_count(p) for p in (trc, c3d, motion)] == [n] * 3
    npt.assert_allclose(markers.marker_frame_count(tmp_path / "coda.tsv"), n, rtol=0.1)
    npt.assert_allclose(markers.marker_duration(motion), 250.0, rtol=0.05)


@pytest.mark.parametrize("stated", [1, 239, 241, 100_000])
def test_a_trc_reads_its_frames_whatever_its_header_states(stated, tmp_path, monkeypatch):
    # read_trc makes its arrays at the header's NumFrames and grows them past it
    monkeypatch.setattr(markers, "READ_ROWS", 50)  # several blocks
    table = _table(rate=100.0, n=240)
    path = markers.write_trc(tmp_path / "trial.trc", table, unit="mm")
    lines = path.read_text().splitlines()
    keys, values = lines[1].split("\t"), lines[2].split("\t")
    values[keys.index("NumFrames")] = str(stated)
    lines[2] = "\t".join(values)
    path.write_text("\n".join(lines) + "\n")
    assert markers.marker_frame_count(path) == stated
    read = markers.read_trc(path)
    assert read.n_frames == 240
    for label in ("WRIST", "ELB"):
        npt.assert_allclose(read.marker(label), table.marker(label), atol=1e-6, err_msg=label)


@pytest.mark.parametrize("kind", ["c3d", "trc", "coda", "bids"])
def test_marker_labels_come_from_the_header_of_each_format(kind, tmp_path):
    table = _table(rate=100.0)
    if kind == "c3d":
        path = markers.write_c3d(tmp_path / "trial.c3d", table)
    elif kind == "trc":
        path = markers.write_trc(tmp_path / "trial.trc", table)
    elif kind == "coda":
        path = _coda_file(table, tmp_path)
    else:
        from armtrack.io import bids

        recording = bids.Recording(100.0, {label: bids.TrackedPoint(label, pos=p)
                                           for label, p in table.positions.items()},
                                   task="reaching", tracking_system="optical")
        path = bids.motion_path(tmp_path, "01", "reaching", "optical")
        bids.write_motion(path, recording)
    assert markers.marker_labels(path) == ["WRIST", "ELB"]
    # a reader that kept one marker still names the file's others in its error
    kept = markers.read_markers(path, labels={"ELB"})
    with pytest.raises(ArmtrackError, match=r"no marker 'HAND' \(the file holds 2: WRIST, ELB;"):
        kept.marker("HAND")


def test_marker_labels_of_what_is_no_marker_file(tmp_path):
    assert markers.marker_labels(tmp_path / "absent.c3d") is None
    (tmp_path / "junk.c3d").write_bytes(b"not a c3d file at all" * 40)
    assert markers.marker_labels(tmp_path / "junk.c3d") is None
    # a table of no file lists what it holds
    with pytest.raises(ArmtrackError, match=r"holds 2: WRIST, ELB;"):
        _table().marker("HAND")


def test_real_c3d_labels_match_ezc3d():
    """A lab's C3D (kineticstoolkit's wheelchair racing capture): the header's labels are
    those ezc3d, an independent reader, finds."""
    path = shared("human-motion", "kinematics_racing_full.c3d")
    theirs = [label.strip() for label in
              ezc3d.c3d(str(path))["parameters"]["POINT"]["LABELS"]["value"]]
    ours = markers.marker_labels(path)
    assert ours == theirs and len(ours) == 46 and "RadialStyloidR" in ours
