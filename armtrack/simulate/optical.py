"""Simulated optical reference: the paper's marker set in a lab frame of its own.

Markers (``tracked_point`` labels) and where they sit:

``wrist_centre``
    the wrist joint centre (midway between the styloids).
``lateral_epicondyle``
    ``LATERAL_EPICONDYLE_OFFSET`` m from the elbow centre along the flexion axis (lateral).
``acromion``
    ``ACROMION_OFFSET`` (subject frame) from the humeral head centre, moving with it.
``trapezius``, ``C7``, ``T5``
    on the upper back; the trapezius marker follows half the shoulder displacement,
    C7 and T5 are fixed to the (still) trunk.
``forearm_wand``, ``upper_arm_wand``
    5 cm wands at mid segment, pointing along the segment's z axis.
``chair_top``, ``chair_bottom``
    on the chair back, defining the vertical.

Skin markers move against the bone (soft-tissue artefact): each arm marker is displaced by
up to ``soft_tissue`` m along a fixed random direction, in proportion to the sine of the
nearest joint's motion.  Positions get white noise, short occlusion gaps (NaN), and are
expressed in a lab frame ``p_lab = R p_world + t``; the optical clock runs ahead of the IMU
clock by ``clock_offset`` s (IMU time ``tau`` is optical time ``tau + clock_offset``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from armtrack.core.rotations import elementary_rotation

from .arm import ArmGeometry, ArmState, flexion_axis_in_upper_arm

LATERAL_EPICONDYLE_OFFSET = 0.03  # m
ACROMION_OFFSET = np.array([0.01, 0.0, 0.04])  # m, subject frame (lateral, anterior, up)
WAND_LENGTH = 0.05  # m
MARKERS = ("wrist_centre", "lateral_epicondyle", "acromion", "trapezius", "T5", "C7",
           "forearm_wand", "upper_arm_wand", "chair_top", "chair_bottom")


@dataclass
class OpticalSettings:
    """Optical system behaviour.

    Attributes
    ----------
    sampling_frequency : float
        Hz (the paper's CODA ran at 200 Hz).
    marker_noise : float
        White noise S.D. per axis, m.
    soft_tissue : float
        Peak soft-tissue displacement of arm markers, m.
    occlusions_per_minute : float
        Mean number of gaps per marker and minute.
    occlusion_length : tuple of float
        Shortest and longest gap, s.
    clock_offset : float
        Optical time minus IMU time of the same instant, s.
    lead, lag : float
        Optical recording starts ``lead`` s before the IMU one and ends ``lag`` s after it.
    lab_rotation, lab_translation : ndarray
        ``lab_from_world`` rotation (3, 3) and translation (3,), m; random when None.
    """

    sampling_frequency: float = 200.0
    marker_noise: float = 0.0005
    soft_tissue: float = 0.003
    occlusions_per_minute: float = 1.0
    occlusion_length: tuple = (0.05, 0.3)
    clock_offset: float = 0.35
    lead: float = 0.35
    lag: float = 0.5
    lab_rotation: np.ndarray | None = None
    lab_translation: np.ndarray | None = None
    extra: dict = field(default_factory=dict)


def marker_positions(geometry: ArmGeometry, state: ArmState,
                     rng: np.random.Generator, soft_tissue: float) -> dict[str, np.ndarray]:
    """True marker positions in the world frame (shoulder start at the origin), m, (N, 3) each."""
    facing = elementary_rotation(2, geometry.facing)
    n = len(state.time)
    ua, fa = state.upper_arm.rotation, state.forearm.rotation
    pose = state.pose
    start_shoulder = np.zeros(3)
    markers = {
        "wrist_centre": state.wrist,
        # on the hinge's axis (oblique to the humerus where the elbow has a carrying angle)
        "lateral_epicondyle": state.elbow + LATERAL_EPICONDYLE_OFFSET * (
            ua @ flexion_axis_in_upper_arm(geometry)),
        "acromion": state.shoulder + facing @ ACROMION_OFFSET,
        "trapezius": 0.5 * state.shoulder + facing @ np.array([-0.08, -0.03, 0.07]),
        "C7": np.tile(start_shoulder + facing @ np.array([-0.18, -0.06, 0.09]), (n, 1)),
        "T5": np.tile(start_shoulder + facing @ np.array([-0.18, -0.09, -0.07]), (n, 1)),
        "forearm_wand": state.elbow + 0.5 * geometry.forearm_length * fa[:, :, 0]
        + WAND_LENGTH * fa[:, :, 2],
        "upper_arm_wand": state.shoulder + 0.5 * geometry.upper_arm_length * ua[:, :, 0]
        + WAND_LENGTH * ua[:, :, 2],
        "chair_top": np.tile(facing @ np.array([-0.1, -0.25, -0.05]), (n, 1)),
        "chair_bottom": np.tile(facing @ np.array([-0.1, -0.25, -0.55]), (n, 1)),
    }
    # soft-tissue artefact driven by the nearest joint's motion
    drivers = {"wrist_centre": pose[:, 4], "lateral_epicondyle": pose[:, 3],
               "acromion": pose[:, 1], "forearm_wand": pose[:, 4], "upper_arm_wand": pose[:, 2]}
    for name, angle in drivers.items():
        direction = rng.standard_normal(3)
        direction /= np.linalg.norm(direction)
        markers[name] = markers[name] + soft_tissue * np.sin(angle)[:, None] * direction
    return markers


def random_lab_transform(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A lab frame with y up (as many optical systems) and a random heading and origin."""
    y_up = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # world z -> lab y
    heading = Rotation.from_euler("y", rng.uniform(-np.pi, np.pi)).as_matrix()
    translation = rng.uniform([-1.0, 0.8, -1.0], [1.0, 1.4, 1.0])
    return heading @ y_up, translation


def corrupt_markers(markers: dict[str, np.ndarray], settings: OpticalSettings,
                    rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Noise, lab frame and occlusion gaps (NaN rows) applied to world-frame markers."""
    out = {}
    fs = settings.sampling_frequency
    for name, world in markers.items():
        lab = world @ settings.lab_rotation.T + settings.lab_translation
        lab = lab + settings.marker_noise * rng.standard_normal(lab.shape)
        n = len(lab)
        n_gaps = rng.poisson(settings.occlusions_per_minute * n / fs / 60.0)
        for _ in range(n_gaps):
            length = int(rng.uniform(*settings.occlusion_length) * fs)
            start = int(rng.integers(0, max(1, n - length)))
            lab[start:start + length] = np.nan
        out[name] = lab
    return out
