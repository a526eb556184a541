"""The simulator's datasets against the official BIDS validator (motion datatype)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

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
