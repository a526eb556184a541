"""Joint centres and joint angles from optical markers.

Default landmark labels are those of the paper's marker set (and of the simulator):
``wrist_centre``, ``lateral_epicondyle``, ``acromion``, ``trapezius``, ``C7``, ``T5``,
``forearm_wand``, ``upper_arm_wand``, ``chair_top``, ``chair_bottom``; a label map renames
them for another lab's set.

Offsets (documented approximations for adults; use a functional centre where possible):

- wrist centre: the marker itself (placed midway between the styloids);
- elbow centre: ``EPICONDYLE_OFFSET`` (3 cm, about half the epicondylar width) medial of
  the lateral epicondyle marker, along the elbow's flexion axis (which points laterally:
  ``upper arm x forearm`` on a right arm, its opposite on a left arm);
- shoulder (humeral head) centre: ``ACROMION_OFFSET`` from the acromion marker in the trunk
  frame, 4 cm below and 1 cm medial; or :func:`functional_centre`, a least-squares sphere fit
  to humerus markers moving about a still shoulder (the idea of SCoRE with one segment's
  markers expressed in the still trunk frame).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from armtrack.core.errors import ArmtrackError
from armtrack.core.geometry import circular_mean
from armtrack.io.markers import MarkerTable

DEFAULT_LABELS = {
    "wrist": "wrist_centre", "epicondyle": "lateral_epicondyle", "acromion": "acromion",
    "C7": "C7", "T5": "T5", "trapezius": "trapezius", "forearm_wand": "forearm_wand",
    "upper_arm_wand": "upper_arm_wand", "chair_top": "chair_top",
    "chair_bottom": "chair_bottom",
}
EPICONDYLE_OFFSET = 0.03  # m
ACROMION_OFFSET = np.array([-0.01, 0.0, -0.04])  # m, trunk frame (lateral, anterior, up)
MIN_FLEXION_FOR_AXIS = np.deg2rad(15.0)


#: the landmarks :func:`joint_centres` and :func:`marker_angles` read (T5 and trapezius are
#: not used by either)
MODEL_LANDMARKS = ("wrist", "epicondyle", "acromion", "C7", "forearm_wand", "upper_arm_wand",
                   "chair_top", "chair_bottom")


def marker_labels(labels: dict | None = None, direct: dict | None = None) -> set[str]:
    """The marker labels a validation reads: ``direct``'s (joint centre to label), else the
    joint-centre model's landmarks under ``labels`` (what a reader need keep of a lab's
    marker set)."""
    if direct:
        return set(direct.values())
    labels = {**DEFAULT_LABELS, **(labels or {})}
    return {labels[landmark] for landmark in MODEL_LANDMARKS}


@dataclass
class JointCentres:
    """Joint centres (N, 3, m, optical frame) and how they were made."""

    wrist: np.ndarray
    elbow: np.ndarray
    shoulder: np.ndarray
    method: dict = field(default_factory=dict)


def _unit(v):
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / norm


def _fill(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Hold the last valid row forwards (the first valid one backwards)."""
    index = np.where(valid, np.arange(len(valid)), -1)
    np.maximum.accumulate(index, out=index)
    first = int(np.argmax(valid)) if valid.any() else 0
    index[index < 0] = first
    return values[index]


#: frames computed at a time by the per-frame steps: their temporaries stay a few MB
#: however long the recording (an hour at 200 Hz is 720000 frames)
BLOCK_FRAMES = 1 << 16


def _blocks(n: int):
    """Slices covering ``range(n)`` :data:`BLOCK_FRAMES` at a time."""
    return (slice(i, min(i + BLOCK_FRAMES, n)) for i in range(0, n, BLOCK_FRAMES))


def trunk_frame(table: MarkerTable, labels: dict | None = None,
                start: int | None = None) -> np.ndarray:
    """Trunk axes in the optical frame, (3, 3) columns lateral (the arm's side), lateral x
    up (anterior for a right arm, posterior for a left), up.

    Up from the chair markers (bottom to top).  Lateral, made horizontal: the upper-arm
    wand's direction in the start pose (first ``start`` frames, arm hanging, wand on the
    lateral upper arm) when there is one, else C7 towards the acromion.  The trunk is taken
    as still.
    """
    labels = {**DEFAULT_LABELS, **(labels or {})}
    up = np.nanmean(table.marker(labels["chair_top"]) - table.marker(labels["chair_bottom"]),
                    axis=0)
    up /= np.linalg.norm(up)
    lateral = np.full(3, np.nan)
    if start and labels["upper_arm_wand"] in table.positions:
        arm_mid = 0.5 * (table.marker(labels["acromion"])[:start]
                         + table.marker(labels["epicondyle"])[:start])
        wand = table.marker(labels["upper_arm_wand"])[:start] - arm_mid
        wand = wand[np.all(np.isfinite(wand), axis=1)]
        if len(wand):
            lateral = wand.mean(axis=0)
    if not np.all(np.isfinite(lateral)):
        lateral = np.nanmean(table.marker(labels["acromion"]) - table.marker(labels["C7"]),
                             axis=0)
    lateral -= (lateral @ up) * up
    lateral /= np.linalg.norm(lateral)
    return np.column_stack([lateral, np.cross(up, lateral), up])


def flexion_axis(shoulder, elbow, wrist, fallback: np.ndarray | None = None) -> np.ndarray:
    """The elbow's flexion (lateral) axis (N, 3): ``upper arm x forearm``, held where the
    elbow is too straight to define it (``fallback`` where never defined)."""
    axis = np.empty(np.shape(elbow))
    valid = np.empty(len(axis), dtype=bool)
    for rows in _blocks(len(axis)):
        cross = np.cross(_unit(elbow[rows] - shoulder[rows]), _unit(wrist[rows] - elbow[rows]))
        valid[rows] = np.linalg.norm(cross, axis=1) > np.sin(MIN_FLEXION_FOR_AXIS)
        valid[rows] &= np.all(np.isfinite(cross), axis=1)
        axis[rows] = _unit(cross)
    if not valid.any():
        if fallback is None:
            raise ValueError("elbow never flexes enough to define its axis")
        return np.tile(fallback, (len(axis), 1))
    return _fill(axis, valid)


def sphere_fit(points: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Common centre (3,) and radii of marker paths on spheres about one point.

    Linear least squares: ``|p|^2 = 2 c.p + (r^2 - |c|^2)`` per marker, shared ``c``.
    """
    rows, rhs = [], []
    for k, path in enumerate(points):
        p = path[np.all(np.isfinite(path), axis=1)]
        block = np.zeros((len(p), 3 + len(points)))
        block[:, :3] = 2 * p
        block[:, 3 + k] = 1.0
        rows.append(block)
        rhs.append(np.sum(p**2, axis=1))
    a, b = np.vstack(rows), np.concatenate(rhs)
    if len(b) < 4 + len(points):
        raise ValueError("too few marker positions for a sphere fit")
    solution = np.linalg.lstsq(a, b, rcond=None)[0]
    centre = solution[:3]
    radii = np.sqrt(solution[3:] + centre @ centre)
    return centre, radii


def functional_centre(table: MarkerTable, labels: dict | None = None) -> np.ndarray:
    """Shoulder centre (3,) from the humerus markers of a trial with the shoulder still."""
    labels = {**DEFAULT_LABELS, **(labels or {})}
    paths = [table.marker(labels["epicondyle"])]
    if labels["upper_arm_wand"] in table.positions:
        paths.append(table.marker(labels["upper_arm_wand"]))
    centre, _ = sphere_fit(paths)
    return centre


def joint_centres(table: MarkerTable, labels: dict | None = None, *,
                  direct: dict | None = None, shoulder: str = "acromion",
                  start: int | None = None, side: str = "right") -> JointCentres:
    """Wrist, elbow and shoulder centres from markers.

    Parameters
    ----------
    table : MarkerTable
    labels : dict, optional
        Landmark name to marker label (see :data:`DEFAULT_LABELS`).
    direct : dict, optional
        ``{"wrist": LABEL, "elbow": LABEL, "shoulder": LABEL}``: take those markers as the
        joint centres with no anatomical offset (the CLI's ``--markers``).
    shoulder : {"acromion", "functional"}
        Shoulder from the acromion with the documented offset, or the sphere fit.
    start : int, optional
        Frames of the static start pose (for the trunk's lateral axis).
    side : {"right", "left"}
        The arm the markers are on (the side the epicondyle marker is lateral to).
    """
    labels = {**DEFAULT_LABELS, **(labels or {})}
    source = table.source or "markers"
    lateral = _lateral_sign(side)
    if direct:
        missing = {"wrist", "elbow", "shoulder"} - set(direct)
        if missing:
            raise ArmtrackError(source, f"--markers lacks {', '.join(sorted(missing))}")
        return JointCentres(*(table.marker(direct[j]) for j in ("wrist", "elbow", "shoulder")),
                            method={"direct": dict(direct)})
    trunk = trunk_frame(table, labels, start)
    wrist = table.marker(labels["wrist"])
    epicondyle = table.marker(labels["epicondyle"])
    if shoulder == "functional":
        centre = functional_centre(table, labels)
        shoulder_path = np.tile(centre, (table.n_frames, 1))
    elif shoulder == "acromion":
        shoulder_path = table.marker(labels["acromion"]) + trunk @ ACROMION_OFFSET
    else:
        raise ArmtrackError(None, f"unknown shoulder centre method {shoulder!r}")
    fallback = trunk[:, 0]
    if labels["upper_arm_wand"] in table.positions:  # a wand on the lateral upper arm
        upper_arm_wand = table.marker(labels["upper_arm_wand"])
        total, count = np.zeros(3), np.zeros(3)
        for rows in _blocks(table.n_frames):  # the nanmean of the wand's direction
            mid = 0.5 * (shoulder_path[rows] + epicondyle[rows])
            wand = _perpendicular(upper_arm_wand[rows] - mid,
                                  _unit(epicondyle[rows] - shoulder_path[rows]))
            seen = np.isfinite(wand)
            total += np.where(seen, wand, 0.0).sum(axis=0)
            count += seen.sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            fallback = total / count
        fallback /= np.linalg.norm(fallback)
    # the axis through the epicondyle is biased by the offset itself: refine the centre
    elbow = epicondyle
    for _ in range(4):
        axis = flexion_axis(shoulder_path, elbow, wrist, fallback=lateral * fallback)
        axis *= lateral * EPICONDYLE_OFFSET
        np.subtract(epicondyle, axis, out=axis)
        elbow = axis
    return JointCentres(wrist, elbow, shoulder_path,
                        method={"shoulder": shoulder, "epicondyle_offset_m": EPICONDYLE_OFFSET,
                                "acromion_offset_m": ACROMION_OFFSET.tolist(), "arm": side})


def _lateral_sign(side: str) -> float:
    """+1 for a right arm, -1 for a left: ``upper arm x forearm`` points laterally on a
    right arm and medially on a left one."""
    if side not in ("right", "left"):
        raise ValueError(f"side must be right or left, got {side!r}")
    return 1.0 if side == "right" else -1.0


def _perpendicular(vector, axis):
    return _unit(vector - np.sum(vector * axis, axis=1, keepdims=True) * axis)


def marker_angles(table: MarkerTable, centres: JointCentres, labels: dict | None = None,
                  start: int | None = None, side: str = "right") -> dict[str, np.ndarray]:
    """Elbow flexion and (if both wands are there) forearm rotation, rad (N,).

    Forearm rotation: the signed angle about the forearm axis from the upper-arm wand to the
    forearm wand (both made perpendicular to the forearm axis), minus its mean over the
    first ``start`` frames (the neutral start pose); on a left arm its opposite, the right
    arm's sign (a pronation reads the same on both sides, as the tracker gives it).
    """
    labels = {**DEFAULT_LABELS, **(labels or {})}
    n = len(centres.wrist)
    flexion = np.empty(n)
    wands = labels["forearm_wand"] in table.positions and \
        labels["upper_arm_wand"] in table.positions
    angle = np.empty(n) if wands else None
    for rows in _blocks(n):
        shoulder, elbow, wrist = (centres.shoulder[rows], centres.elbow[rows],
                                  centres.wrist[rows])
        upper = _unit(elbow - shoulder)
        fore = _unit(wrist - elbow)
        flexion[rows] = np.arccos(np.clip(np.sum(upper * fore, axis=1), -1, 1))
        if wands:
            w_fore = _perpendicular(table.marker(labels["forearm_wand"])[rows]
                                    - 0.5 * (elbow + wrist), fore)
            w_upper = _perpendicular(table.marker(labels["upper_arm_wand"])[rows]
                                     - 0.5 * (shoulder + elbow), fore)
            angle[rows] = np.arctan2(np.sum(np.cross(w_upper, w_fore) * fore, axis=1),
                                     np.sum(w_upper * w_fore, axis=1))
    out = {"elbow_flexion": flexion}
    if wands:
        if start:
            ok = np.isfinite(angle[:start])
            if ok.any():
                angle = angle - circular_mean(angle[:start])
        out["forearm_rotation"] = _lateral_sign(side) * ((angle + np.pi) % (2 * np.pi) - np.pi)
    return out
