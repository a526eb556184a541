"""The simulator's datasets against the official BIDS validator (motion datatype)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from armtrack.simulate import make_demo


def _validator():
    exe = shutil.which("bids-validator-deno", path=str(Path(sys.executable).parent))
    if exe is None:
        pytest.skip("bids-validator-deno is not installed (pip install -e '.[dev]')")
    return exe


def test_demo_subject_is_valid_bids(tmp_path):
    exe = _validator()
    root = make_demo(tmp_path / "demo", subjects=["01"], tasks=("reaching", "shrugging"))
    proc = subprocess.run([exe, str(root), "--json"], capture_output=True, text=True,
                          timeout=300)
    report = json.loads(proc.stdout)
    issues = report["issues"]["issues"]
    errors = [i for i in issues if i.get("severity") == "error"]
    assert not errors, [(i["code"], i.get("location")) for i in errors][:10]
    # and it did look at our motion files
    assert report["summary"]["dataTypes"] == ["motion"] or "motion" in report["summary"][
        "dataTypes"]


def test_validator_catches_a_broken_file(tmp_path):
    exe = _validator()
    root = make_demo(tmp_path / "demo", subjects=["01"], tasks=("reaching",))
    channels = next(root.glob("sub-01/motion/*imu_channels.tsv"))
    channels.write_text(channels.read_text().replace("units", "unit"))
    proc = subprocess.run([exe, str(root), "--json"], capture_output=True, text=True,
                          timeout=300)
    errors = [i for i in json.loads(proc.stdout)["issues"]["issues"]
              if i.get("severity") == "error"]
    assert errors


def test_a_study_begun_by_imports_is_valid_bids(tmp_path):
    """A new dataset whose first recordings are imports (a lab's optical export, a real MT
    Manager export, real Xbus captures): each command writes the dataset description BIDS
    requires, the first one only, and the official validator finds no error."""
    from armtrack.cli import main
    from armtrack.io import markers
    from tests.conftest import shared

    exe = _validator()
    root = tmp_path / "study"
    t = np.arange(400) / 100.0
    table = markers.MarkerTable(100.0, {"WRJ": np.column_stack([np.sin(t), t, 0 * t]),
                                        "LEL": np.column_stack([t, np.cos(t), 1 + 0 * t])})
    table.positions["LEL"][50:70] = np.nan
    assert main(["import", "markers", str(markers.write_trc(tmp_path / "r.trc", table)),
                 "--out", str(root), "--task", "reaching"]) == 0
    description = root / "dataset_description.json"
    first = json.loads(description.read_text())
    assert first["Name"] == "study" and first["GeneratedBy"][0]["Name"] == "armtrack import markers"
    export = shared("mtmanager", "MT_012005D6_009-001_00B421E6.txt")
    assert main(["import", "mtmanager", str(export), "--out", str(root), "--points", "forearm",
                 "--task", "reaching"]) == 0
    captures = [shared("xbus", name, "output.bin") for name in ("capture1", "capture5")]
    assert main(["import", "xbus", *map(str, captures), "--out", str(root), "--subject", "02",
                 "--task", "reaching"]) == 0
    assert json.loads(description.read_text()) == first  # the study's own, kept
    proc = subprocess.run([exe, str(root), "--json"], capture_output=True, text=True,
                          timeout=300)
    issues = json.loads(proc.stdout)["issues"]["issues"]
    errors = [i for i in issues if i.get("severity") == "error"]
    assert not errors, [(i["code"], i.get("location")) for i in errors][:10]
