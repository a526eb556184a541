"""The vectorised TSV writer against Python's own number formatting."""

import numpy as np
import pytest

from armtrack.io import tsv


def python_cell(value: float, decimals: int) -> str:
    if np.isnan(value):
        return "n/a"
    text = f"{value:.{decimals}f}"
    # a negative number that rounds to zero is written without its sign
    return text[1:] if text.startswith("-") and not text.strip("-0.") else text


@pytest.mark.parametrize("parallel", [False, True])
def test_cells_match_python_formatting(parallel):
    rng = np.random.default_rng(3)
    rows = 3 * tsv._CHUNK_ROWS + 17  # several chunks, a ragged last one
    scales = 10.0 ** np.array([-7, -3, 0, 2, 5, 0, -1, 3])
    values = rng.standard_normal((rows, len(scales))) * scales
    values[rng.random(values.shape) < 0.01] = np.nan
    values[:5, 0] = [0.0, -0.0, -4e-8, 4e-8, -0.0]  # zeros and values rounding to zero
    values[5, :] = [-1e-12, 123456.5, -999.9999999, 9.5, -0.5, 1.5, 2.5, 1e6]
    decimals = [6, 12, 0, 4, 2, 0, 3, 1]
    text = tsv.format_table(values, decimals, parallel=parallel).decode()
    lines = text.split("\n")
    assert lines[-1] == "" and len(lines) == rows + 1
    ours = [line.split("\t") for line in lines[:-1]]
    expected = [[python_cell(v, d) for v, d in zip(row, decimals, strict=True)]
                for row in values.tolist()]
    assert ours == expected


def test_refuses_infinite_and_too_large_values():
    with pytest.raises(ValueError, match="infinite"):
        tsv.format_table(np.array([[np.inf]]), 3)
    with pytest.raises(ValueError, match="too large"):
        tsv.format_table(np.array([[1e15]]), 6)


@pytest.mark.parametrize("ahead", [1, 4])
def test_written_file_is_the_formatted_table(tmp_path, monkeypatch, ahead):
    # the threads format a few chunks ahead of the writer; the file must be the same text
    monkeypatch.setattr(tsv, "_PARALLEL_CELLS", 0)
    monkeypatch.setattr(tsv, "_AHEAD", ahead)
    rng = np.random.default_rng(5)
    values = rng.standard_normal((7 * tsv._CHUNK_ROWS + 3, 3))
    path = tmp_path / "table.tsv"
    tsv.write_table(path, values, [6, 4, 9], header=["a", "b", "c"])
    expected = b"a\tb\tc\n" + tsv.format_table(values, [6, 4, 9], parallel=False)
    assert path.read_bytes() == expected
    with tsv.ArrayWriter(tmp_path / "blocks.tsv", ["time", "elbow_flexion", "q0"]) as writer:
        writer.write(values[:100])
        writer.write(values[100:])
    assert (tmp_path / "blocks.tsv").read_bytes() == path.read_bytes().replace(
        b"a\tb\tc", b"time\telbow_flexion\tq0")


@pytest.mark.parametrize("parallel", [False, True])
def test_columns_side_by_side_are_written_as_the_stacked_table(tmp_path, monkeypatch,
                                                               parallel):
    # what armtrack track writes: (N,) and (N, 3) blocks, never stacked whole
    monkeypatch.setattr(tsv, "_PARALLEL_CELLS", 0)
    rng = np.random.default_rng(8)
    rows = 2 * tsv._CHUNK_ROWS + 5
    blocks = [np.arange(rows) / 100.0, rng.standard_normal((rows, 3)),
              rng.standard_normal(rows) * 90.0, (rng.random(rows) < 0.1).astype(float)]
    blocks[1][7, 2] = np.nan
    columns = ["time", "wrist_x", "wrist_y", "wrist_z", "elbow_flexion", "interpolated"]
    stacked = tmp_path / "stacked.tsv"
    tsv.write_array(stacked, np.column_stack(blocks), columns)
    apart = tmp_path / "apart.tsv"
    tsv.write_side_by_side(apart, blocks, columns)
    assert apart.read_bytes() == stacked.read_bytes()
    text = b"".join(tsv.iter_side_by_side(blocks, tsv.named_decimals(columns),
                                          parallel=parallel))
    assert b"time\twrist_x\twrist_y\twrist_z\telbow_flexion\tinterpolated\n" + text \
        == stacked.read_bytes()


@pytest.mark.parametrize("blocks, message", [
    ([np.zeros(3), np.zeros((4, 2))], "same N rows"),
    ([np.zeros((3, 2, 1))], "same N rows"),
    ([np.zeros(3), np.full((3, 2), np.inf)], "infinite"),
])
def test_side_by_side_refuses_blocks_that_do_not_make_a_table(blocks, message):
    with pytest.raises(ValueError, match=message):
        tsv.iter_side_by_side(blocks, 3)
