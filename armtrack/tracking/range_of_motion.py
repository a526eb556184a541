"""Range of motion: each joint angle's extremes over a recording, as a clinic reports them.

A goniometer's range of motion is the arc between a joint's extreme positions.  Over a
tracked recording that is the least and greatest value each angle reaches, and the arc
between them.  This summary does not need every absolute angle: a strap tilted within the
elbow's flexion plane adds a constant to flexion (see ``armtrack.tracking.elbow_axes``),
which moves both extremes by the same amount and leaves the arc as it was.

Angles (rad) are those of :class:`armtrack.tracking.kinematics.JointAngles`:

- elbow flexion, 0 with the elbow straight;
- forearm rotation, relative to the start pose, so only its arc is absolute;
- the ISB shoulder angles (Wu et al. 2005): plane of elevation, elevation and axial
  rotation.  Below :data:`MIN_ELEVATION_FOR_PLANE` of elevation the plane of elevation and
  the axial rotation cannot be told apart (the Y-X-Y sequence's gimbal lock: a hanging arm
  has no plane).  Their ranges leave out those samples, and they are NaN where the arm
  never rises that far.

An angle's extremes are taken about its circular mean, so a range that straddles
+-180 deg (a plane of elevation behind the body) is not read as a full turn.  The
extremes are then the mean plus the least and greatest offsets: the minimum can fall
below -180 deg, or the maximum rise above 180 deg, and the maximum is never below the
minimum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armtrack.core.rotations import wrap_angle

#: rad; below this humeral elevation the ISB plane of elevation and axial rotation are not
#: separable (Wu et al. 2005 warn of the gimbal lock near zero elevation)
MIN_ELEVATION_FOR_PLANE = np.deg2rad(20.0)
#: the angles of :func:`arm_range_of_motion`, in its order
ANGLE_NAMES = ("elbow flexion", "forearm rotation", "shoulder plane of elevation",
               "shoulder elevation", "shoulder axial rotation")


@dataclass(frozen=True)
class AngleRange:
    """One angle's extremes over a recording.

    Attributes
    ----------
    angle : str
        Which angle (one of :data:`ANGLE_NAMES` for :func:`arm_range_of_motion`).
    minimum, maximum : float
        rad; NaN where no sample was used.
    samples : int
        Samples the extremes were taken over (finite, and in the ``use`` mask).
    """

    angle: str
    minimum: float
    maximum: float
    samples: int

    @property
    def extent(self) -> float:
        """rad, the arc between the extremes (the range of motion itself)."""
        return self.maximum - self.minimum


def angle_range(angle: str, values: np.ndarray, use: np.ndarray | None = None) -> AngleRange:
    """The extremes of one angle (N,) rad over the samples where it is finite and ``use``
    (N,) bool holds (every finite sample by default), taken about its circular mean (module
    docstring)."""
    values = np.asarray(values, dtype=float)
    keep = np.isfinite(values)
    if use is not None:
        keep &= np.asarray(use, dtype=bool)
    taken = values[keep]
    if not len(taken):
        return AngleRange(angle, float("nan"), float("nan"), 0)
    centre = float(np.angle(np.mean(np.exp(1j * taken))))
    offsets = wrap_angle(taken - centre)
    return AngleRange(angle, centre + float(offsets.min()), centre + float(offsets.max()),
                      int(len(taken)))


def shoulder_raised(shoulder_angles: np.ndarray,
                    min_elevation: float = MIN_ELEVATION_FOR_PLANE) -> np.ndarray:
    """(N,) bool: where the ISB elevation of ``shoulder_angles`` (N, 3), rad, is at least
    ``min_elevation`` rad, so that the plane of elevation and the axial rotation mean
    something (False where it is NaN)."""
    shoulder_angles = np.asarray(shoulder_angles, dtype=float)
    if shoulder_angles.ndim != 2 or shoulder_angles.shape[1] != 3:
        raise ValueError(f"shoulder angles must be (N, 3), not {shoulder_angles.shape}")
    with np.errstate(invalid="ignore"):
        return shoulder_angles[:, 1] >= min_elevation


def arm_range_of_motion(elbow_flexion: np.ndarray, forearm_rotation: np.ndarray,
                        shoulder_angles: np.ndarray,
                        min_elevation: float = MIN_ELEVATION_FOR_PLANE) -> list[AngleRange]:
    """The range of motion of the arm's five angles over a recording.

    Parameters
    ----------
    elbow_flexion, forearm_rotation : ndarray (N,)
        rad.
    shoulder_angles : ndarray (N, 3)
        rad: ISB plane of elevation, elevation, axial rotation.
    min_elevation : float
        rad; the plane of elevation's and the axial rotation's ranges use only the samples
        with at least this elevation.

    Returns
    -------
    list of AngleRange
        In the order of :data:`ANGLE_NAMES`.
    """
    raised = shoulder_raised(shoulder_angles, min_elevation)
    shoulder_angles = np.asarray(shoulder_angles, dtype=float)
    columns = (elbow_flexion, forearm_rotation, shoulder_angles[:, 0], shoulder_angles[:, 1],
               shoulder_angles[:, 2])
    uses = (None, None, raised, None, raised)
    return [angle_range(name, values, use)
            for name, values, use in zip(ANGLE_NAMES, columns, uses, strict=True)]
