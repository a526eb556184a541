"""The README's accuracy table quotes reports/benchmarks.md (written by `make bench`): every
number in it must be the benchmark's, so the two cannot drift apart."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: README row -> (benchmark task, benchmark column)
ROWS = {"reaching wrist (cm)": ("reaching", "wrist"),
        "reaching elbow (cm)": ("reaching", "elbow"),
        "reaching elbow flexion (deg)": ("reaching", "flexion"),
        "shrugging shoulder (cm)": ("shrugging", "shoulder"),
        "forearm rotation (deg)": ("rotation", "rotation")}
COLUMNS = [(profile, method) for profile in ("ideal", "realistic")
           for method in ("armtrack", "armtrack, axes calibration",
                          "armtrack, axes + upper-arm calibration", "vqf", "zhou2008")]


def _table(lines, start):
    rows = []
    for line in lines[start:]:
        if not line.startswith("|"):
            if rows:
                break
            continue
        rows.append([cell.strip() for cell in line.strip().strip("|").split("|")])
    return rows[2:]  # header and rule


def _section(lines, title):
    return next(i for i, line in enumerate(lines) if line.startswith(title))


def test_readme_accuracy_table_is_the_benchmarks():
    bench = (ROOT / "reports" / "benchmarks.md").read_text().splitlines()
    scored = _table(bench, _section(bench, "## Scored as the paper scored"))
    header = ["profile", "task", "method", "wrist", "elbow", "shoulder", "flexion", "rotation"]
    measured = {(r[0], r[1], r[2]): dict(zip(header[3:], r[3:], strict=True)) for r in scored}
    readme = (ROOT / "README.md").read_text().splitlines()
    quoted = _table(readme, _section(readme, "### Measured accuracy"))
    assert {r[0] for r in quoted} == set(ROWS)
    for row in quoted:
        task, column = ROWS[row[0]]
        for (profile, method), cell in zip(COLUMNS, row[2:], strict=True):
            value = cell.split()[0]  # "1.29 (held fixed)"
            assert value == measured[(profile, task, method)][column], (row[0], profile, method)


def test_readme_quotes_the_restrapped_calibration_as_measured():
    """The README's warning against a calibration of straps done again quotes the
    benchmark's summary line (cells worse than VQF, mean ratios) and reaching flexion."""
    import re

    bench = (ROOT / "reports" / "benchmarks.md").read_text().splitlines()
    start = _section(bench, "## An axes calibration after the straps were done again")
    summary = next(line for line in bench[start:] if line.startswith("- armtrack:"))
    found = re.search(r"straps re-done: above 1 in (\d+) of (\d+) cells, mean ratio to VQF "
                      r"wrist (\d+\.\d+), flexion (\d+\.\d+)", summary)
    worse, cells, wrist, flexion = found.groups()
    reaching = next(r for r in _table(bench, start) if r[0] == "reaching")
    flexions = [float(v) for v in reaching[3].split("(")[0].split("/")]
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert f"worse than plain VQF in {worse} of {cells} cells" in readme
    assert f"mean ratio to it {wrist} for the wrist and {flexion} for flexion" in readme
    restrapped, none, same, vqf = (f"{flexions[i]:.1f}°" for i in (2, 0, 1, 3))
    assert (f"reaching flexion {restrapped} against {none} without a calibration, {same} "
            f"with one of the same straps and {vqf} for plain VQF") in readme


def test_readme_quotes_the_length_from_the_motion_as_measured():
    """The README's reason for keeping the tape's lengths quotes the benchmark's realistic
    100 Hz row (the length fitted to the accelerations against the tape's)."""
    bench = (ROOT / "reports" / "benchmarks.md").read_text().splitlines()
    rows = _table(bench, _section(bench, "## The upper arm's length from the motion"))
    motion, _, tape = next(r[2:] for r in rows if r[:2] == ["realistic", "100"])
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert (f"the upper arm's length fitted to the accelerations is {motion} cm off (RMS) on "
            f"realistic reaching at 100 Hz, against the tape's {tape} cm") in readme


def test_readme_quotes_the_constraint_misfit_as_measured():
    """The README's figures for the tracking notebook's check of the frames (the elbow
    constraint's misfit) are the benchmark's realistic medians, to the tenth."""
    bench = (ROOT / "reports" / "benchmarks.md").read_text().splitlines()
    rows = _table(bench, _section(bench, "## The elbow's constraint as a check"))
    median = {r[0]: float(r[2]) for r in rows if r[1] in ("realistic", "real markers")}
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert (f"median {median['reaching']:.1f}° on realistic reaching, "
            f"{median['circle']:.1f}° on circles") in readme
    assert f"about {median['racing']:.0f}° on IMUs synthesised from a real arm's markers" in readme


def test_readme_quotes_the_range_of_motion_as_measured():
    """The README's range-of-motion figures are the benchmark's realistic armtrack cells:
    reaching flexion's range and ends, the rotation test's forearm rotation."""
    bench = (ROOT / "reports" / "benchmarks.md").read_text().splitlines()
    rows = {(r[0], r[1], r[2]): r for r in _table(bench, _section(bench, "## Range of motion"))}
    flexion = rows[("realistic", "reaching", "elbow flexion")]
    rotation = rows[("realistic", "rotation", "forearm rotation")]
    readme = " ".join((ROOT / "README.md").read_text().split())
    ours = {name: row[k].split(" / ")[0] for name, row, k in (
        ("range", flexion, 4), ("ends", flexion, 6))}
    assert (f"flexion's range is {ours['range']}° RMS off the truth and its ends "
            f"{ours['ends']}°") in readme
    short = rotation[5].lstrip("-")
    assert f"comes out {short}° short of a {float(rotation[3]):.0f}° range" in readme
    assert rotation[5].startswith("-")


def test_readme_quotes_the_ranges_per_repetition_as_measured():
    """The README's per-repetition range figures are the benchmark's realistic reaching
    flexion row (bias, limits of agreement, repetitions)."""
    bench = (ROOT / "reports" / "benchmarks.md").read_text().splitlines()
    start = _section(bench, "## Range of motion per repetition")
    row = next(r for r in _table(bench, start) if r[:3] == ["realistic", "reaching",
                                                           "elbow flexion"])
    bias = row[5].split(" / ")[0]
    low, high = row[7].split(" to ")
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert (f"realistic reaching's flexion range comes out {bias}° off the markers' on "
            f"average, limits of agreement {low}° to {high}°") in readme
    assert f"{row[3]} repetitions" in readme


def _imu_repetition_figures(bench: list[str]) -> tuple[str, str, str, str]:
    """The IMU-only repetitions section's summary line: sessions whose repetitions are the
    truth's, of how many, and the range of flexion's per-repetition range RMS (deg)."""
    import re

    start = _section(bench, "## Range of motion per repetition, from the IMUs alone")
    line = next(line for line in bench[start:] if line.startswith("The tracked arm's"))
    return re.search(
        r"truth's in (\d+) of (\d+) sessions; elbow flexion's range per repetition is "
        r"(\d+\.\d+)-(\d+\.\d+) deg RMS", line).groups()


def test_readme_quotes_the_imu_repetitions_as_measured():
    """The README's figures for repetitions cut on the tracked arm are the benchmark's
    summary line."""
    bench = (ROOT / "reports" / "benchmarks.md").read_text().splitlines()
    agree, total, low, high = _imu_repetition_figures(bench)
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert (f"the tracked arm's repetitions are the truth's in {agree} of {total} sessions, "
            f"and elbow flexion's range per repetition is {low}-{high}° RMS") in readme


def test_the_tracking_notebook_quotes_the_repetitions_as_measured():
    """Step 9 of the tracking notebook quotes the two repetition sections' figures."""
    import json

    bench = (ROOT / "reports" / "benchmarks.md").read_text().splitlines()
    agree, total, low, high = _imu_repetition_figures(bench)
    optical = next(r for r in _table(bench, _section(bench, "## Range of motion per repetition"))
                   if r[:3] == ["realistic", "reaching", "elbow flexion"])
    low_limit, high_limit = optical[7].split(" to ")
    notebook = json.loads((ROOT / "notebooks" / "03_track.ipynb").read_text())
    step = next("".join(c["source"]) for c in notebook["cells"]
                if c.get("id") == "repetitions-why")
    assert f"{agree} of {total} sessions" in step and f"{low}-{high}° RMS" in step
    assert (f"{optical[5].split(' / ')[0]}° off on average (limits of agreement "
            f"{low_limit}° to {high_limit}°") in step


def test_readme_quotes_the_6d_table_as_measured():
    """The README's paragraph on recording without magnetometers quotes the benchmark's
    realistic 25-Hz rows (flexion: armtrack 9D / armtrack 6D / hinge correction only)."""
    bench = (ROOT / "reports" / "benchmarks.md").read_text().splitlines()
    rows = _table(bench, _section(bench, "## Without a magnetometer"))
    flexion = {r[2]: r[6].split(" / ") for r in rows if r[:2] == ["25", "realistic"]}
    readme = " ".join((ROOT / "README.md").read_text().split())
    nine, six, hinge = flexion["reaching"][:3]
    assert (f"{six}° on reaching (with magnetometers {nine}°, the hinge correction alone "
            f"{hinge}°)") in readme
    for task, name in (("circle", "circles"), ("rectangle", "rectangles")):
        nine, six, hinge = flexion[task][:3]
        assert f"{six}° on {name} ({nine}°, {hinge}°)" in readme
    shrug, rotation = flexion["shrugging"], flexion["rotation"]
    assert (f"flexion {shrug[1]}° and {rotation[1]}° against {shrug[0]}° and {rotation[0]}° "
            "with magnetometers") in readme


def test_readme_quotes_the_shoulder_during_reaching_as_measured():
    """The README's reason for holding the shoulder still during reaching quotes the
    benchmark's shoulder table (a perfect shoulder, the rhythm with the protraction alone,
    the range the single effects invent, the realistic rhythm)."""
    bench = (ROOT / "reports" / "benchmarks.md").read_text().splitlines()
    rows = _table(bench, _section(bench, "## The shoulder during reaching"))
    cells = {r[0]: dict(zip(("default", "rhythm", "truth"), r[1:4], strict=True)) for r in rows}
    invented = {c: cells[c]["rhythm"] for c in
                ("length_error", "mount_spread", "strap_tilt", "acc_calibration")}
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert f"A perfect shoulder estimate would score {cells['realistic']['truth']} cm" in readme
    assert (f"follows it ({cells['protraction']['rhythm']} cm against "
            f"{cells['protraction']['default']} cm held still)") in readme
    assert (f"invent movement ({invented['length_error']} and {invented['mount_spread']} cm), "
            f"as the straps' tilt and the accelerometers' calibration do "
            f"({invented['strap_tilt']} and {invented['acc_calibration']} cm)") in readme
    assert f"and all of them {cells['realistic']['rhythm']} cm" in readme


def test_readme_quotes_what_the_realistic_errors_are_made_of():
    """The README's account of the realistic misses quotes the benchmark's decomposition:
    the constant's share of the flexion error and the rotation error's slopes."""
    import re

    bench = (ROOT / "reports" / "benchmarks.md").read_text().splitlines()
    start = _section(bench, "## What the realistic flexion and rotation errors are made of")
    text = next(line for line in bench[start:] if line.startswith("In every task"))
    share = re.search(r"the constant carries (\d+)-(\d+) %", text).groups()
    slopes = re.search(r"slopes ([+-]\d\.\d+) to ([+-]\d\.\d+)", text).groups()
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert f"{share[0]}-{share[1]} % of its square" in readme
    assert f"slopes of {slopes[0]} to {slopes[1]} deg per deg" in readme


def test_readme_summary_quotes_the_realistic_matrix_as_measured():
    """The README's summary of the realistic profile quotes the robustness matrix's 25-Hz
    summary line (cells worse than VQF, mean ratios, shoulder) and the axes calibration's
    mean ratios."""
    import re

    bench = (ROOT / "reports" / "benchmarks.md").read_text().splitlines()
    matrix = next(line for line in bench if line.startswith("- 25 Hz, realistic profile:"))
    worse, cells = re.search(r"above 1 in (\d+) of (\d+) cells", matrix).groups()
    wrist, flexion = re.search(r"mean ratio wrist (\d\.\d+), flexion (\d\.\d+)", matrix).groups()
    shrugs = re.search(r"realistic continuous shrugs (\d\.\d+) cm", matrix).group(1)
    reaching = re.search(r"realistic reaching \(protraction\) (\d\.\d+) cm", matrix).group(1)
    axes = next(line for line in bench if line.startswith("- 25 Hz, realistic:"))
    ratios = re.search(r"with the axes calibration wrist (\d\.\d+), flexion (\d\.\d+), .*"
                       r"with the axes and upper-arm calibration wrist (\d\.\d+), flexion "
                       r"(\d\.\d+)", axes).groups()
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert f"worse than plain VQF in {worse} of {cells} task and quantity cells" in readme
    assert f"mean ratio to VQF is {wrist} for the wrist and {flexion} for flexion" in readme
    assert (f"same straps (`calibrate-axes` on a forearm rotation recording) {ratios[0]} and "
            f"{ratios[1]}, and with a humeral rotation test too {ratios[2]} and {ratios[3]}"
            ) in readme
    assert (f"the shoulder is {shrugs} cm during continuous shrugs and {reaching} cm during "
            "reaching") in readme
