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

from armtrack.core.arm_frames import arm_segment_frames
from armtrack.core.errors import ArmtrackError
from armtrack.core.geometry import circular_mean
from armtrack.core.rotations import from_rotation, twist_angle
from armtrack.core.row_store import row_blocks
from armtrack.io.markers import MarkerTable, missing_marker_message
from armtrack.validation.streamed_stats import NanMean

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
        return {label for spec in direct.values() for label in direct_labels(spec)}
    labels = {**DEFAULT_LABELS, **(labels or {})}
    return {labels[landmark] for landmark in MODEL_LANDMARKS}


#: joins the markers whose midpoint a ``--markers`` joint is (``A+B``)
MIDPOINT_JOIN = "+"


def direct_labels(spec: str) -> list[str]:
    """The marker labels of one joint of a ``direct`` map: ``LABEL``, or ``A+B(+...)`` for
    their midpoint (ISB, Wu et al. 2005: the elbow's centre midway between the epicondyles,
    the wrist's between the styloids)."""
    return [label.strip() for label in spec.split(MIDPOINT_JOIN)]


def direct_centre(spec: str, positions) -> np.ndarray:
    """One joint of a ``direct`` map: the positions (M, 3), m, of its marker, or the mean of
    its markers' where ``spec`` joins several (:func:`direct_labels`; NaN in a frame where
    any of them is); ``positions(label)`` gives a marker's (M, 3) or raises
    ArmtrackError naming the file."""
    parts = [positions(label) for label in direct_labels(spec)]
    if len(parts) == 1:
        return parts[0]
    centre = np.mean(parts, axis=0)
    centre[~np.all(np.isfinite(centre), axis=1)] = np.nan  # a marker unseen: no centre
    return centre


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


def _fill(values: np.ndarray, valid: np.ndarray, carry: np.ndarray | None = None
          ) -> np.ndarray:
    """Hold the last valid row forwards; before the first valid one, ``carry`` (the last
    valid row of the frames before these), else the first valid row backwards."""
    index = np.where(valid, np.arange(len(valid)), -1)
    np.maximum.accumulate(index, out=index)
    if carry is not None:
        values = np.vstack([values, carry[None]])  # index -1: the carried row
        return values[index]
    first = int(np.argmax(valid)) if valid.any() else 0
    index[index < 0] = first
    return values[index]


#: frames computed at a time by the per-frame steps: their temporaries stay a few MB
#: however long the recording (an hour at 200 Hz is 720000 frames)
BLOCK_FRAMES = 1 << 16


def _blocks(n: int):
    """Slices covering ``range(n)`` :data:`BLOCK_FRAMES` at a time."""
    return row_blocks(n, BLOCK_FRAMES)


class MarkerBlock(dict):
    """Marker label to positions (M, 3, m, optical frame) of consecutive frames, with the
    file they came from (for the error when a landmark's marker is missing)."""

    def __init__(self, positions: dict, source=None):
        super().__init__(positions)
        self.source = source or "markers"

    def need(self, label: str) -> np.ndarray:
        """Positions of ``label``; ArmtrackError naming the file when it is absent."""
        if label not in self:
            raise ArmtrackError(self.source, missing_marker_message(label, self.source, self))
        return self[label]


class SphereSums:
    """The normal equations of :func:`sphere_fit`, accumulated over blocks of the marker
    paths (a recording too long to hold): ``|p|^2 = 2 c.p + (r_k^2 - |c|^2)`` per marker
    ``k``, shared centre ``c``."""

    def __init__(self, markers: int):
        self.markers = markers
        self.normal = np.zeros((3 + markers, 3 + markers))
        self.right = np.zeros(3 + markers)
        self.rows = 0
        self.origin = None  # the first position: sums about it stay well conditioned

    def add(self, paths: list[np.ndarray]) -> None:
        """Blocks (M_k, 3) of each marker's path, in the order of the markers."""
        for k, path in enumerate(paths):
            p = path[np.all(np.isfinite(path), axis=1)]
            if self.origin is None and len(p):
                self.origin = p[0].copy()
            if len(p):
                p = p - self.origin
            design = np.zeros((len(p), 3 + self.markers))
            design[:, :3] = 2 * p
            design[:, 3 + k] = 1.0
            self.normal += design.T @ design
            self.right += design.T @ np.sum(p**2, axis=1)
            self.rows += len(p)

    def solve(self) -> tuple[np.ndarray, np.ndarray]:
        """Centre (3,) and radii (markers,)."""
        if self.rows < 4 + self.markers:
            raise ValueError("too few marker positions for a sphere fit")
        solution = np.linalg.solve(self.normal, self.right)
        centre = solution[:3]
        return centre + self.origin, np.sqrt(solution[3:] + centre @ centre)


def sphere_fit(points: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Common centre (3,) and radii of marker paths (each (N_k, 3), m) on spheres about one
    point: linear least squares, ``|p|^2 = 2 c.p + (r^2 - |c|^2)`` per marker, shared
    ``c`` (:class:`SphereSums`)."""
    sums = SphereSums(len(points))
    sums.add(points)
    return sums.solve()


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
    sums = _TrunkSums(labels, start, labels["upper_arm_wand"] in table.positions)
    sums.add(_table_block(table, labels))
    return sums.frame()


class _TrunkSums:
    """What :func:`trunk_frame` takes of the markers, accumulated block by block; the start
    pose from the first block (which must hold it)."""

    def __init__(self, labels: dict, start: int | None, wand: bool):
        self.labels, self.start, self.wand = labels, start, wand
        self.up, self.c7 = NanMean(), NanMean()
        self.lateral = None
        self.missing, self.source = None, None

    def add(self, block: MarkerBlock) -> None:
        labels = self.labels
        self.source = block.source
        self.up.add(block.need(labels["chair_top"]) - block.need(labels["chair_bottom"]))
        if labels["C7"] in block and labels["acromion"] in block:
            self.c7.add(block[labels["acromion"]] - block[labels["C7"]])
        else:
            self.missing = labels["C7"] if labels["C7"] not in block else labels["acromion"]
        if self.lateral is None and self.start and self.wand:
            start = self.start
            arm_mid = 0.5 * (block.need(labels["acromion"])[:start]
                             + block.need(labels["epicondyle"])[:start])
            wand = block[labels["upper_arm_wand"]][:start] - arm_mid
            wand = wand[np.all(np.isfinite(wand), axis=1)]
            self.lateral = wand.mean(axis=0) if len(wand) else np.full(3, np.nan)

    def frame(self) -> np.ndarray:
        up = self.up.mean()
        up /= np.linalg.norm(up)
        lateral = np.full(3, np.nan) if self.lateral is None else self.lateral.copy()
        if not np.all(np.isfinite(lateral)):
            if self.missing:  # C7 towards the acromion was needed
                MarkerBlock({}, self.source).need(self.missing)
            lateral = self.c7.mean()
        lateral -= (lateral @ up) * up
        lateral /= np.linalg.norm(lateral)
        return np.column_stack([lateral, np.cross(up, lateral), up])


def flexion_axis(shoulder, elbow, wrist, fallback: np.ndarray | None = None, *,
                 carry: np.ndarray | None = None) -> np.ndarray:
    """The elbow's flexion (lateral) axis (N, 3): ``upper arm x forearm``, held where the
    elbow is too straight to define it (``fallback`` where never defined).

    ``carry``: the last defined axis (3,) of the frames before these (a recording computed
    in windows), held until these define one."""
    return _flexion_axis(shoulder, elbow, wrist, fallback, carry)[0]


def _flexion_axis(shoulder, elbow, wrist, fallback, carry):
    """:func:`flexion_axis` and the last axis it defined (None where none was)."""
    axis = np.empty(np.shape(elbow))
    valid = np.empty(len(axis), dtype=bool)
    for rows in _blocks(len(axis)):
        cross = np.cross(_unit(elbow[rows] - shoulder[rows]), _unit(wrist[rows] - elbow[rows]))
        valid[rows] = np.linalg.norm(cross, axis=1) > np.sin(MIN_FLEXION_FOR_AXIS)
        valid[rows] &= np.all(np.isfinite(cross), axis=1)
        axis[rows] = _unit(cross)
    if not valid.any():
        if carry is not None:
            return np.tile(carry, (len(axis), 1)), carry
        if fallback is None:
            raise ValueError("elbow never flexes enough to define its axis")
        return np.tile(fallback, (len(axis), 1)), None
    last = axis[len(valid) - 1 - int(np.argmax(valid[::-1]))].copy()
    return _fill(axis, valid, carry), last


def functional_centre(table: MarkerTable, labels: dict | None = None) -> np.ndarray:
    """Shoulder centre (3,) from the humerus markers of a trial with the shoulder still."""
    labels = {**DEFAULT_LABELS, **(labels or {})}
    humerus = _humerus_labels(labels, table.positions)
    sums = SphereSums(len(humerus))
    sums.add([table.marker(label) for label in humerus])
    return sums.solve()[0]


def _humerus_labels(labels: dict, present) -> list[str]:
    """The humerus markers a functional centre is fitted to."""
    return [labels["epicondyle"]] + ([labels["upper_arm_wand"]]
                                     if labels["upper_arm_wand"] in present else [])


@dataclass
class CentreModel:
    """What the joint-centre model takes from the whole recording, before any frame's
    centres can be computed.

    Attributes
    ----------
    labels : dict
        Landmark name to marker label (:data:`DEFAULT_LABELS` and the renames).
    side : {"right", "left"}
    shoulder : {"acromion", "functional"}
    trunk : ndarray (3, 3)
        :func:`trunk_frame`, columns in the optical frame.
    fallback : ndarray (3,)
        The flexion axis (optical frame) where the elbow never flexes enough to define one:
        the upper-arm wand's mean direction perpendicular to the upper arm, else the trunk's
        lateral axis (signed for the arm's side).
    centre : ndarray (3,) or None
        The functional shoulder centre, m (``shoulder="functional"``).
    """

    labels: dict
    side: str
    shoulder: str
    trunk: np.ndarray
    fallback: np.ndarray
    centre: np.ndarray | None = None

    def method(self) -> dict:
        """How the centres were made (``sync.json``'s ``joint_centres``)."""
        return {"shoulder": self.shoulder, "epicondyle_offset_m": EPICONDYLE_OFFSET,
                "acromion_offset_m": ACROMION_OFFSET.tolist(), "arm": self.side}


def fit_centre_model(blocks, labels: dict | None = None, *, shoulder: str = "acromion",
                     start: int | None = None, side: str = "right") -> CentreModel:
    """The :class:`CentreModel` of a recording given as blocks of frames.

    Parameters
    ----------
    blocks : callable
        Called with no argument, gives an iterable of :class:`MarkerBlock`, consecutive
        blocks of frames; called twice (the wand's direction
        needs the trunk's frame).  The first block holds the ``start`` frames.
    labels, shoulder, start, side
        As :func:`joint_centres`.
    """
    labels = {**DEFAULT_LABELS, **(labels or {})}
    lateral = _lateral_sign(side)
    if shoulder not in ("acromion", "functional"):
        raise ArmtrackError(None, f"unknown shoulder centre method {shoulder!r}")
    trunk_sums = sphere = None
    for block in blocks():
        if trunk_sums is None:
            wand = labels["upper_arm_wand"] in block
            trunk_sums = _TrunkSums(labels, start, wand)
            humerus = _humerus_labels(labels, block)
            sphere = SphereSums(len(humerus)) if shoulder == "functional" else None
        trunk_sums.add(block)
        if sphere is not None:
            sphere.add([block.need(label) for label in humerus])
    trunk = trunk_sums.frame()
    model = CentreModel(labels, side, shoulder, trunk, lateral * trunk[:, 0],
                        sphere.solve()[0] if sphere is not None else None)
    if trunk_sums.wand:  # a wand on the lateral upper arm
        direction = NanMean()
        for block in blocks():  # the nanmean of the wand's direction
            shoulder_path = _shoulder_path(block, model)
            epicondyle = block.need(labels["epicondyle"])
            for rows in _blocks(len(epicondyle)):
                mid = 0.5 * (shoulder_path[rows] + epicondyle[rows])
                direction.add(_perpendicular(block[labels["upper_arm_wand"]][rows] - mid,
                                             _unit(epicondyle[rows] - shoulder_path[rows])))
        fallback = direction.mean()
        model.fallback = lateral * fallback / np.linalg.norm(fallback)
    return model


def _shoulder_path(block: MarkerBlock, model: CentreModel) -> np.ndarray:
    """The shoulder centre (M, 3) of a block of frames."""
    if model.centre is not None:
        return np.tile(model.centre, (len(block.need(model.labels["epicondyle"])), 1))
    return block.need(model.labels["acromion"]) + model.trunk @ ACROMION_OFFSET


#: refinements of the elbow centre (the flexion axis through the epicondyle marker is
#: biased by the offset itself)
ELBOW_REFINEMENTS = 4


def centres_of(block: MarkerBlock, model: CentreModel, carry: list | None = None
               ) -> tuple[JointCentres, list]:
    """Wrist, elbow and shoulder centres (M, 3, m, optical frame) of a block of frames.

    ``carry``: what the frames before this block handed on (the last defined flexion axis
    of each refinement of the elbow centre), None for a recording's first block; returned
    for the next block, with None where this block and those before it never defined an
    axis (the elbow never flexed: the model's fallback was used).
    """
    labels = model.labels
    carry = list(carry) if carry is not None else [None] * ELBOW_REFINEMENTS
    wrist = block.need(labels["wrist"])
    epicondyle = block.need(labels["epicondyle"])
    shoulder_path = _shoulder_path(block, model)
    elbow = epicondyle
    offset = _lateral_sign(model.side) * EPICONDYLE_OFFSET
    for k in range(ELBOW_REFINEMENTS):
        axis, last = _flexion_axis(shoulder_path, elbow, wrist, model.fallback, carry[k])
        carry[k] = last
        axis *= offset
        np.subtract(epicondyle, axis, out=axis)
        elbow = axis
    return JointCentres(wrist, elbow, shoulder_path, method=model.method()), carry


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
        joint centres with no anatomical offset (the CLI's ``--markers``); ``A+B`` for the
        midpoint of markers ``A`` and ``B`` (:func:`direct_centre`).
    shoulder : {"acromion", "functional"}
        Shoulder from the acromion with the documented offset, or the sphere fit.
    start : int, optional
        Frames of the static start pose (for the trunk's lateral axis).
    side : {"right", "left"}
        The arm the markers are on (the side the epicondyle marker is lateral to).
    """
    source = table.source or "markers"
    if direct:
        check_direct(direct, source)
        return JointCentres(*(direct_centre(direct[j], table.marker)
                              for j in ("wrist", "elbow", "shoulder")),
                            method={"direct": dict(direct)})
    labels = {**DEFAULT_LABELS, **(labels or {})}
    block = _table_block(table, labels)
    model = fit_centre_model(lambda: [block], labels, shoulder=shoulder, start=start,
                             side=side)
    return centres_of(block, model)[0]


def check_direct(direct: dict, source) -> None:
    """A ``--markers`` map must name all three joints."""
    missing = {"wrist", "elbow", "shoulder"} - set(direct)
    if missing:
        raise ArmtrackError(source, f"--markers lacks {', '.join(sorted(missing))}")
    for joint, spec in direct.items():
        if not all(direct_labels(spec)):
            raise ArmtrackError(source, f"--markers: {joint}={spec} names an empty label "
                                f"(LABEL, or LABEL{MIDPOINT_JOIN}LABEL for a midpoint)")


def _table_block(table: MarkerTable, labels: dict) -> MarkerBlock:
    """The model's markers of a whole table as one block."""
    return MarkerBlock({labels[k]: table.positions[labels[k]] for k in MODEL_LANDMARKS
                        if labels[k] in table.positions}, table.source)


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
    raw = raw_marker_angles(_table_block(table, labels), centres, labels)
    return finish_marker_angles(raw, rotation_offset(raw, start), side)


def direct_marker_angles(table: MarkerTable, centres: JointCentres, direct: dict,
                         start: int | None = None, side: str = "right"
                         ) -> dict[str, np.ndarray]:
    """:func:`marker_angles` of a ``direct`` map (:func:`direct_raw_angles`): elbow
    flexion, and forearm rotation where the elbow and the wrist are midpoints of two
    markers, referred to the first ``start`` frames (the neutral start pose), rad (N,)."""
    raw = direct_raw_angles(table.marker, centres, direct, side)
    return finish_marker_angles(raw, rotation_offset(raw, start), side)


def raw_marker_angles(block: MarkerBlock, centres: JointCentres, labels: dict
                      ) -> dict[str, np.ndarray]:
    """Elbow flexion and the wands' uncorrected angle (``wand_angle``, rad, not yet
    referred to the start pose nor signed for the arm's side: :func:`finish_marker_angles`),
    (M,) each, of a block of frames."""
    wands = labels["forearm_wand"] in block and labels["upper_arm_wand"] in block

    def twist_vectors(rows, shoulder, elbow, wrist):
        # each wand from its segment's middle
        return (block[labels["upper_arm_wand"]][rows] - 0.5 * (shoulder + elbow),
                block[labels["forearm_wand"]][rows] - 0.5 * (elbow + wrist))

    return _flexion_and_twist(centres, twist_vectors if wands else None)


def direct_raw_angles(positions, centres: JointCentres, direct: dict, side: str = "right"
                      ) -> dict[str, np.ndarray]:
    """:func:`raw_marker_angles` of a ``direct`` map's joint centres: elbow flexion, and
    where the elbow and the wrist are each the midpoint of two markers (lateral and medial
    epicondyle, radial and ulnar styloid, in that order: :func:`direct_labels`) the
    forearm's twist as the tracker defines it (``wand_angle``, as :func:`raw_marker_angles`
    gives the wands': not yet referred to the start pose nor signed for the side), rad
    (M,).

    The segments' frames are built from the pairs as the simulator builds them from a
    lab's markers (:func:`armtrack.core.arm_frames.arm_segment_frames`), and the twist is
    that of
    :func:`armtrack.tracking.kinematics.forearm_rotation`: about the forearm's axis, of the
    forearm's rotation from the upper arm (swing-twist), so that a real elbow's carrying
    angle and its axes' departures from a hinge count as the tracker counts them.
    ``positions(label)`` gives a marker's (M, 3), m.
    """
    pairs = [direct_labels(direct[joint]) for joint in ("elbow", "wrist")]
    raw = _flexion_and_twist(centres, None)
    if not all(len(pair) == 2 for pair in pairs):
        return raw
    from scipy.spatial.transform import Rotation

    (lateral, medial), (radial, ulnar) = pairs
    twist = np.full(len(centres.wrist), np.nan)
    for rows in _blocks(len(twist)):
        upper, fore = arm_segment_frames(
            centres.shoulder[rows], centres.elbow[rows], centres.wrist[rows],
            positions(lateral)[rows] - positions(medial)[rows],
            positions(radial)[rows] - positions(ulnar)[rows], side)
        seen = np.all(np.isfinite(upper), axis=(1, 2)) & np.all(np.isfinite(fore),
                                                                 axis=(1, 2))
        relative = np.einsum("nji,njk->nik", upper[seen], fore[seen])  # upper_from_fore
        if len(relative):
            quat = from_rotation(Rotation.from_matrix(relative))
            twist[np.flatnonzero(seen) + rows.start] = twist_angle(quat, _X_AXIS)
    # a left arm's in its mirrored frames, as the wands' angle: finish_marker_angles gives
    # it the right arm's sign
    return raw | {"wand_angle": twist}


_X_AXIS = np.array([1.0, 0.0, 0.0])


def _flexion_and_twist(centres: JointCentres, twist_vectors) -> dict[str, np.ndarray]:
    """Elbow flexion (the angle between the upper arm's and the forearm's lines) and, with
    ``twist_vectors(rows, shoulder, elbow, wrist)`` giving an upper-arm-fixed and a
    forearm-fixed vector (M, 3) each, the signed angle about the forearm from the first
    to the second, both made perpendicular to it (``wand_angle``), rad (N,)."""
    n = len(centres.wrist)
    flexion = np.empty(n)
    angle = None if twist_vectors is None else np.empty(n)
    for rows in _blocks(n):
        shoulder, elbow, wrist = (centres.shoulder[rows], centres.elbow[rows],
                                  centres.wrist[rows])
        upper = _unit(elbow - shoulder)
        fore = _unit(wrist - elbow)
        flexion[rows] = np.arccos(np.clip(np.sum(upper * fore, axis=1), -1, 1))
        if angle is not None:
            upper_vector, fore_vector = twist_vectors(rows, shoulder, elbow, wrist)
            w_upper = _perpendicular(upper_vector, fore)
            w_fore = _perpendicular(fore_vector, fore)
            angle[rows] = np.arctan2(np.sum(np.cross(w_upper, w_fore) * fore, axis=1),
                                     np.sum(w_upper * w_fore, axis=1))
    return {"elbow_flexion": flexion} | ({} if angle is None else {"wand_angle": angle})


def rotation_offset(raw: dict, start: int | None) -> float:
    """The wands' mean angle (rad) over the first ``start`` frames of a recording's first
    block (:func:`raw_marker_angles`): the neutral start pose; 0 without it."""
    angle = raw.get("wand_angle")
    if angle is None or not start or not np.isfinite(angle[:start]).any():
        return 0.0
    return circular_mean(angle[:start])


def finish_marker_angles(raw: dict, offset: float, side: str) -> dict[str, np.ndarray]:
    """:func:`raw_marker_angles` as :func:`marker_angles` gives them: the forearm
    rotation referred to the start pose (``offset``, :func:`rotation_offset`) and signed
    for the arm's side."""
    out = {"elbow_flexion": raw["elbow_flexion"]}
    if "wand_angle" in raw:
        angle = raw["wand_angle"] - offset
        out["forearm_rotation"] = _lateral_sign(side) * ((angle + np.pi) % (2 * np.pi) - np.pi)
    return out
