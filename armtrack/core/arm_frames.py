"""The arm's segment frames from anatomical landmarks, in the package's conventions.

Upper arm: x from the shoulder to the elbow, z towards the lateral epicondyle (made normal
to x), y = z x x.  Forearm: x from the elbow to the wrist, y towards the radial styloid
(thumb side; normal to x) on a right arm and away from it on a left arm, z = x x y.  On a
right arm in the start pose with the forearm neutral, y is anterior and z lateral; a left
arm's frames are the mirror image's (:mod:`armtrack.core.mirror`).  Used where segments are
built from markers: the simulator's IMUs from a lab's markers
(:mod:`armtrack.simulate.from_markers`) and the validation's angles from them
(:mod:`armtrack.validation.joint_centres`), so that both read an arm alike.
"""

from __future__ import annotations

import numpy as np


def _unit(v: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):  # an unseen marker: NaN rows
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _unit_normal_to(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """The unit part of vectors ``v`` (N, 3) normal to unit ``axis`` vectors (N, 3)."""
    return _unit(v - np.sum(v * axis, axis=1, keepdims=True) * axis)


def arm_segment_frames(shoulder: np.ndarray, elbow: np.ndarray, wrist: np.ndarray,
                       epicondyles: np.ndarray, styloids: np.ndarray, side: str = "right"
                       ) -> tuple[np.ndarray, np.ndarray]:
    """``world_from_segment`` of the upper arm and the forearm (module docstring).

    Parameters
    ----------
    shoulder, elbow, wrist : ndarray (N, 3)
        Joint centres, m, any one frame.
    epicondyles : ndarray (N, 3)
        Lateral less medial epicondyle, m (the elbow's flexion axis, about).
    styloids : ndarray (N, 3)
        Radial less ulnar styloid, m.
    side : {"right", "left"}

    Returns
    -------
    upper_arm, forearm : ndarray (N, 3, 3)
        Columns the segment's x, y, z axes in the joint centres' frame; NaN rows where a
        landmark is.
    """
    x_upper = _unit(elbow - shoulder)
    z_upper = _unit_normal_to(epicondyles, x_upper)
    upper = np.stack([x_upper, np.cross(z_upper, x_upper), z_upper], axis=2)
    x_fore = _unit(wrist - elbow)
    thumb = 1.0 if side == "right" else -1.0  # a left forearm's y points away from it
    y_fore = _unit_normal_to(thumb * styloids, x_fore)
    fore = np.stack([x_fore, y_fore, np.cross(x_fore, y_fore)], axis=2)
    return upper, fore
