"""BIDS-Motion reading and writing: round trips, units, channel order, bad input."""

import json

import numpy as np
import numpy.testing as npt
import pandas as pd
import pytest

from armtrack.core.errors import ArmtrackError
from armtrack.io import bids
from armtrack.simulate import simulate_task


@pytest.fixture(scope="module")
def session():
    return simulate_task("reaching", seed=4, duration=8.0)


def assert_lossless(actual, expected):
    """Equal to 12 significant digits of the column peak, at most 12 decimals (the writer)."""
    peak = np.nanmax(np.abs(expected), axis=0)
    npt.assert_array_equal(np.isnan(actual), np.isnan(expected))
    assert np.all(np.nan_to_num(np.abs(actual - expected)) <= np.maximum(1e-11 * peak, 1e-12))


def _write(tmp_path, session, name="sub-01_task-reaching_tracksys-imu_motion.tsv", **kw):
    path = tmp_path / "sub-01" / "motion" / name
    return bids.write_motion(path, session.imu, **kw)


def test_round_trip_imu_and_optical(tmp_path, session):
    path = _write(tmp_path, session)
    back = bids.read_motion(path)
    assert back.sampling_frequency == 25.0 and back.task == "reaching"
    assert back.subject == "01" and back.tracking_system == "imu"
    for name, point in session.imu.points.items():
        for kind in ("acc", "gyr", "mag"):
            assert_lossless(getattr(back.points[name], kind), getattr(point, kind))
    opt = bids.write_motion(tmp_path / "sub-01/motion/sub-01_task-reaching_tracksys-optical_motion.tsv",
                            session.optical)
    back = bids.read_motion(opt)
    for name, point in session.optical.points.items():
        assert_lossless(back.points[name].pos, point.pos)
    assert np.isnan(np.concatenate([p.pos for p in back.points.values()])).any()


def test_units_and_shuffled_channel_order(tmp_path, session):
    path = _write(tmp_path, session, units={"ACCEL": "g", "GYRO": "deg/s", "MAGN": "nT"})
    channels_path, _ = bids.sidecar_paths(path)
    channels = pd.read_csv(channels_path, sep="\t")
    values = pd.read_csv(path, sep="\t", header=None).to_numpy()
    # the file really is in those units: a still accelerometer reads about 1 g
    acc_z = [i for i, r in channels.iterrows() if r.type == "ACCEL"]
    npt.assert_allclose(np.linalg.norm(values[:40, acc_z[:3]], axis=1), 9.81 / 9.80665, rtol=1e-05, atol=0.02)
    order = np.random.default_rng(0).permutation(len(channels))
    channels.iloc[order].to_csv(channels_path, sep="\t", index=False)
    np.savetxt(path, values[:, order], delimiter="\t", fmt="%.12g")
    back = bids.read_motion(path)
    for name, point in session.imu.points.items():
        np.testing.assert_allclose(back.points[name].gyr, point.gyr, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(back.points[name].acc, point.acc, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(back.points[name].mag, point.mag, rtol=1e-8, atol=1e-10)


def test_positions_in_mm(tmp_path, session):
    path = bids.write_motion(tmp_path / "sub-01/motion/sub-01_task-x_tracksys-optical_motion.tsv",
                             session.optical, units={"POS": "mm"})
    raw = pd.read_csv(path, sep="\t", header=None, na_values="n/a").to_numpy()
    assert np.nanmax(np.abs(raw)) > 100  # millimetres in the file
    back = bids.read_motion(path)
    np.testing.assert_allclose(back.points["wrist_centre"].pos,
                               session.optical.points["wrist_centre"].pos, rtol=1e-8, atol=1e-9)


def test_never_overwrites(tmp_path, session):
    path = _write(tmp_path, session)
    before = path.read_bytes()
    with pytest.raises(ArmtrackError, match="not overwritten"):
        _write(tmp_path, session)
    assert path.read_bytes() == before


def test_participants(tmp_path):
    table = pd.DataFrame({"upper_arm_length": [0.3, 0.31], "forearm_length": [0.25, 0.26]},
                         index=["01", "02"])
    bids.write_participants(tmp_path, table)
    back = bids.read_participants(tmp_path)
    assert back.loc["02", "forearm_length"] == 0.26
    assert (tmp_path / "participants.tsv").read_text().startswith("participant_id")


def _corrupt(tmp_path, session, how):
    path = _write(tmp_path, session)
    channels_path, json_path = bids.sidecar_paths(path)
    how(path, channels_path, json_path)
    return path


BAD = {
    "missing sidecar": (lambda p, c, j: c.unlink(), "missing sidecar"),
    "missing json": (lambda p, c, j: j.unlink(), "missing sidecar"),
    "absent channel": (lambda p, c, j: c.write_text(c.read_text() + "extra\tx\tACCEL\thand\tm/s^2\t25\n"),
                       "lists 19 channels"),
    "unknown unit": (lambda p, c, j: c.write_text(c.read_text().replace("rad/s", "furlong/s")),
                     "unknown unit 'furlong/s'"),
    "duplicate channel": (lambda p, c, j: c.write_text(c.read_text().replace("forearm_accel_y", "forearm_accel_x")),
                          "duplicate channel name"),
    "non-numeric": (lambda p, c, j: p.write_text(p.read_text().replace("\t", "\tabc", 1)),
                    "non-numeric value 'abc"),
    "truncated": (lambda p, c, j: p.write_bytes(p.read_bytes()[:-40]),
                  "truncated file: last row has [0-9]+ values"),
    "short first row": (lambda p, c, j: p.write_text("0.0\t1.0\n" + p.read_text()),
                        "row 1 has 2 values, the channels table lists 18"),
    "bad json": (lambda p, c, j: j.write_text("{"), "invalid JSON"),
    "no rate": (lambda p, c, j: j.write_text(json.dumps({"TaskName": "x"})), "SamplingFrequency"),
    "mixed rate": (lambda p, c, j: c.write_text(c.read_text().replace("\t25.0\n", "\t100\n", 1)),
                   "mixed rates"),
    "missing component": (lambda p, c, j: c.write_text(c.read_text().replace("\tz\tGYRO\tforearm", "\tw\tGYRO\tforearm")),
                          "lacks component"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_names_file_and_problem(tmp_path, session, case):
    how, message = BAD[case]
    path = _corrupt(tmp_path, session, how)
    with pytest.raises(ArmtrackError, match=message) as info:
        bids.read_motion(path)
    assert "sub-01_task-reaching_tracksys-imu" in str(info.value)
    assert "\n" not in str(info.value)


def test_missing_point_and_kind(tmp_path, session):
    back = bids.read_motion(_write(tmp_path, session))
    with pytest.raises(ArmtrackError, match="no tracked point 'hand'"):
        back.point("hand", "ACCEL")
    with pytest.raises(ArmtrackError, match="no POS"):
        back.point("forearm", "POS")


def test_latency_channel_read_as_timestamps(tmp_path, session):
    path = _write(tmp_path, session)
    channels_path, _ = bids.sidecar_paths(path)
    channels = pd.read_csv(channels_path, sep="\t")
    channels.loc[len(channels)] = ["t", "n/a", "LATENCY", "n/a", "ms", 25.0]
    channels.to_csv(channels_path, sep="\t", index=False)
    values = pd.read_csv(path, sep="\t", header=None).to_numpy()
    times = np.arange(len(values)) * 40.0
    np.savetxt(path, np.column_stack([values, times]), delimiter="\t", fmt="%.12g")
    back = bids.read_motion(path)
    np.testing.assert_allclose(back.timestamps, times / 1000)


def test_iter_motion_of_some_points_reads_their_channels_as_read_whole(tmp_path):
    rng = np.random.default_rng(5)
    points = {name: bids.TrackedPoint(name, pos=rng.normal(size=(50, 3)))
              for name in ("a", "b", "c")}
    path = bids.write_motion(tmp_path / "sub-01_task-x_tracksys-optical_motion.tsv",
                             bids.Recording(200.0, points))
    whole = bids.read_motion(path)
    parts = list(bids.iter_motion(path, 20, points={"c", "a"}))
    assert [len(p.points["a"].pos) for p in parts] == [20, 20, 10]
    assert all(sorted(p.points) == ["a", "c"] for p in parts)
    for name in ("a", "c"):
        npt.assert_array_equal(np.vstack([p.points[name].pos for p in parts]),
                               whole.points[name].pos, err_msg=name)


@pytest.mark.parametrize("content", [
    b"1\t2\n3\t4\n",
    b"1\t2\n3\t4",  # no line end after the last row
    b"1\t2\n\n\n3\t4\n",  # consecutive blank lines
    b"1\t2\r\n\r\n\r\n3\t4\r\n",  # the same with Windows line ends
    b"\n1\t2\n3\t4\n\n",  # a blank line first and last
    b"\r\n\r\n1\t2\r\n",
])
@pytest.mark.parametrize("block", [1, 2, 3, 5, 1 << 24])  # blank lines across the blocks read
def test_count_rows_counts_what_pandas_parses(tmp_path, monkeypatch, content, block):
    import io

    path = tmp_path / "rows.tsv"
    path.write_bytes(content)
    monkeypatch.setattr(bids, "_COUNT_BLOCK", block)
    parsed = pd.read_csv(io.BytesIO(content), sep="\t", header=None, skip_blank_lines=True)
    assert bids.count_rows(path) == len(parsed)


def test_a_missing_participants_file_says_what_it_holds(tmp_path, capsys):
    from armtrack.cli import main

    assert main(["report", "--all", "--data", str(tmp_path), "--out",
                 str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.endswith("participants.tsv: participants file not found (a TSV with columns "
                        "participant_id, upper_arm_length and forearm_length in m, and arm "
                        "right or left: one row per subject, e.g. sub-01)")
    # and it is read as written: the lengths, the arm
    (tmp_path / "participants.tsv").write_text(
        "participant_id\tupper_arm_length\tforearm_length\tarm\nsub-01\t0.31\t0.27\tleft\n")
    table = bids.read_participants(tmp_path)
    assert table.loc["01", "arm"] == "left" and table.loc["01", "upper_arm_length"] == 0.31


def test_a_subjects_lengths_join_the_participants_table_without_losing_anything(tmp_path):
    (tmp_path / "participants.tsv").write_text(
        "participant_id\tage\tupper_arm_length\nsub-01\t54\t0.31\n")
    (tmp_path / "participants.json").write_text('{"age": {"Units": "years"}}\n')
    bids.record_participant(tmp_path, "01", upper_arm_length=0.31, forearm_length=0.26)
    bids.record_participant(tmp_path, "02", upper_arm_length=0.29, forearm_length=0.25)
    table = bids.read_participants(tmp_path)
    assert list(table.index) == ["01", "02"] and table.loc["01", "age"] == 54
    npt.assert_allclose(table.loc[["01", "02"], ["upper_arm_length", "forearm_length"]],
                        [[0.31, 0.26], [0.29, 0.25]])
    described = json.loads((tmp_path / "participants.json").read_text())
    assert described["age"] == {"Units": "years"} and "forearm_length" in described
    before = (tmp_path / "participants.tsv").read_bytes()
    with pytest.raises(ArmtrackError, match=r"participants.tsv: sub-01's upper_arm_length is "
                       r"0.31 m already; not changed to 0.35 m"):
        bids.record_participant(tmp_path, "01", upper_arm_length=0.35)
    with pytest.raises(ArmtrackError, match="upper arm length 31.0 m is implausible"):
        bids.record_participant(tmp_path, "03", upper_arm_length=31.0)
    assert (tmp_path / "participants.tsv").read_bytes() == before
    assert bids.record_participant(tmp_path, "04") is None


def test_an_import_with_lengths_is_trackable_and_a_conflict_imports_nothing(tmp_path, capsys):
    from armtrack.cli import main
    from armtrack.tracking.pipeline import segment_lengths
    from tests.conftest import shared

    captures = [str(shared("xbus", name, "output.bin")) for name in ("capture1", "capture5")]
    assert main(["import", "xbus", *captures, "--out", str(tmp_path), "--task", "reaching",
                 "--upper-arm-length", "0.3", "--forearm-length", "0.26"]) == 0
    path = bids.motion_path(tmp_path, "01", "reaching", "imu")
    assert segment_lengths(path, None, None) == (0.3, 0.26)
    capsys.readouterr()
    assert main(["import", "xbus", *captures, "--out", str(tmp_path), "--task", "rotation",
                 "--upper-arm-length", "0.33"]) == 2
    assert "sub-01's upper_arm_length is 0.3 m already" in capsys.readouterr().err
    assert not bids.motion_path(tmp_path, "01", "rotation", "imu").exists()
