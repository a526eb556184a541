"""Which arm a recording describes, and a left arm's recording mirrored into a right arm's.

The side is named, most specific first, by the recording's ``_motion.json`` (field
:data:`SIDE_FIELD`) or by the dataset's ``participants.tsv`` (column :data:`SIDE_COLUMN`),
``left`` or ``right`` (``L``/``R`` accepted, any case).  A recording that names none is a
right arm, with a warning (:func:`side_of`).

The mirror is the one of :mod:`armtrack.core.mirror` (Wu et al. 2005's recommendation for
left shoulders) applied to every signal of a recording.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np

from armtrack.core import mirror
from armtrack.core.errors import ArmtrackError, ArmtrackWarning

from . import bids

SIDES = ("right", "left")
#: ``_motion.json`` field and ``participants.tsv`` column naming the arm
SIDE_FIELD = "TrackedArm"
SIDE_COLUMN = "arm"
_SPELLINGS = {"right": "right", "r": "right", "left": "left", "l": "left"}


def check_side(value, source) -> str:
    """``right`` or ``left`` from a spelling of it; ArmtrackError naming ``source`` else."""
    side = _SPELLINGS.get(str(value).strip().lower())
    if side is None:
        raise ArmtrackError(source, f"arm {value!r} is neither left nor right")
    return side


def named_side(recording: bids.Recording) -> str | None:
    """The side the recording's sidecar or its dataset's participants.tsv names, else None.

    Raises
    ------
    ArmtrackError
        Naming the file, when it names something that is not a side.
    """
    source = recording.path or "recording"
    if recording.metadata.get(SIDE_FIELD) not in (None, "", "n/a"):
        json_path = bids.sidecar_paths(recording.path)[1] if recording.path else source
        return check_side(recording.metadata[SIDE_FIELD], json_path)
    if recording.path is None or recording.subject is None:
        return None
    root = bids.dataset_root(recording.path)
    participants = root / "participants.tsv"
    if not participants.exists():
        return None
    table = bids.read_participants(root)
    if SIDE_COLUMN not in table.columns or recording.subject not in table.index:
        return None
    value = table.loc[recording.subject, SIDE_COLUMN]
    if not isinstance(value, str) and not np.isfinite(value):
        return None
    return check_side(value, participants)


def side_of(recording: bids.Recording, given: str | None = None) -> str:
    """The arm to track: ``given`` (checked), else :func:`named_side`, else ``right`` with an
    :class:`ArmtrackWarning` that no side was given."""
    source = recording.path or "recording"
    if given is not None:
        return check_side(given, source)
    side = named_side(recording)
    if side is None:
        warnings.warn(f"{source}: no arm named (participants.tsv column {SIDE_COLUMN!r} or "
                      f"sidecar field {SIDE_FIELD!r}); tracked as a right arm",
                      ArmtrackWarning, stacklevel=2)
        return "right"
    return side


def mirror_point(point: bids.TrackedPoint) -> bids.TrackedPoint:
    """A tracked point's signals mirrored (:mod:`armtrack.core.mirror`): body-frame vectors
    by ``D``, rates by ``-D``, positions by ``M``, orientations ``M R D``, DeltaQ ``D R D``."""
    def apply(function, values):
        return None if values is None else function(values)

    return replace(point, acc=apply(mirror.mirror_body_vectors, point.acc),
                   gyr=apply(mirror.mirror_body_rates, point.gyr),
                   mag=apply(mirror.mirror_body_vectors, point.mag),
                   pos=apply(mirror.mirror_positions, point.pos),
                   quat=apply(mirror.mirror_orientations, point.quat),
                   delta_q=apply(mirror.mirror_increments, point.delta_q),
                   delta_v=apply(mirror.mirror_body_vectors, point.delta_v))


def mirror_recording(recording: bids.Recording) -> bids.Recording:
    """The recording of the mirror-image arm (a left arm's as a right arm's, and back).

    Positions are mirrored in the recording's own frame (x negated), a mirror in a vertical
    plane when that frame's vertical is its z or y axis; one in another vertical plane than
    the world's differs from it by a turn about the vertical only.
    """
    return replace(recording, points={k: mirror_point(p) for k, p in recording.points.items()},
                   metadata=dict(recording.metadata))
