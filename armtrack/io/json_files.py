"""Small JSON files a user keeps between commands (calibrations): written once, never
over an existing file, and read back with a one-line error naming the file."""

from __future__ import annotations

import json
from pathlib import Path

from armtrack.core.errors import ArmtrackError


def save_new(path: str | Path, data: dict) -> Path:
    """Write ``data`` as indented JSON to a new file (ArmtrackError if it exists)."""
    path = Path(path)
    if path.exists():
        raise ArmtrackError(path, "exists already; not overwritten")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path


def load(path: str | Path, what: str):
    """The JSON value in ``path``; ArmtrackError naming the file where it is missing
    (``what``: the kind of file, for the message) or not JSON."""
    path = Path(path)
    if not path.exists():
        raise ArmtrackError(path, f"{what} file not found")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ArmtrackError(path, f"invalid JSON ({exc})") from None
