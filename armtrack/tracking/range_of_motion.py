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

An angle is read two ways, within +-180 deg and within 0-360 deg, and the narrower of its
two spans is its range, so that a range straddling +-180 deg (a plane of elevation behind
the body) is not read as a full turn; its extremes are then given within 0-360 deg, the
maximum never below the minimum.  Both readings need only each reading's least and
greatest value, so a recording tracked in windows gets the same range from its windows'
(:class:`RangeSums`) as from the whole.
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


#: rad: two readings' spans closer than this are the same span
TIE = 1e-9


@dataclass(frozen=True)
class RangeSums:
    """What an angle's range needs of the samples seen so far: its least and greatest value
    read within +-180 deg and within 0-360 deg, rad, and how many samples.  Windows add up
    (:meth:`add`), and :meth:`range` is the same as :func:`angle_range` of all of them."""

    low: float = np.inf
    high: float = -np.inf
    low_turned: float = np.inf
    high_turned: float = -np.inf
    samples: int = 0

    def add(self, values: np.ndarray, use: np.ndarray | None = None) -> RangeSums:
        """These sums and those of ``values`` (N,) rad, where finite and ``use`` (N,)
        bool holds."""
        values = np.asarray(values, dtype=float)
        keep = np.isfinite(values)
        if use is not None:
            keep &= np.asarray(use, dtype=bool)
        taken = wrap_angle(values[keep])
        if not len(taken):
            return self
        turned = np.mod(taken, 2.0 * np.pi)
        return RangeSums(min(self.low, float(taken.min())), max(self.high, float(taken.max())),
                         min(self.low_turned, float(turned.min())),
                         max(self.high_turned, float(turned.max())),
                         self.samples + int(len(taken)))

    def range(self, angle: str) -> AngleRange:
        """The :class:`AngleRange` of the samples summed, named ``angle``."""
        if not self.samples:
            return AngleRange(angle, float("nan"), float("nan"), 0)
        # a tie (every value within -180..0 deg: both spans the same but for rounding) is
        # read within +-180 deg, so that windows and the whole agree on it
        if self.high - self.low <= self.high_turned - self.low_turned + TIE:
            return AngleRange(angle, self.low, self.high, self.samples)
        return AngleRange(angle, self.low_turned, self.high_turned, self.samples)


def angle_range(angle: str, values: np.ndarray, use: np.ndarray | None = None) -> AngleRange:
    """The extremes of one angle (N,) rad over the samples where it is finite and ``use``
    (N,) bool holds (every finite sample by default), read so that a range across +-180
    deg is not a whole turn (module docstring)."""
    return RangeSums().add(values, use).range(angle)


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


def arm_range_sums(elbow_flexion: np.ndarray, forearm_rotation: np.ndarray,
                   shoulder_angles: np.ndarray, sums: list[RangeSums] | None = None,
                   min_elevation: float = MIN_ELEVATION_FOR_PLANE) -> list[RangeSums]:
    """:class:`RangeSums` of the arm's five angles (in the order of :data:`ANGLE_NAMES`;
    arguments as :func:`arm_range_of_motion`'s), added to ``sums`` (those of the windows
    before, if any)."""
    raised = shoulder_raised(shoulder_angles, min_elevation)
    shoulder_angles = np.asarray(shoulder_angles, dtype=float)
    columns = (elbow_flexion, forearm_rotation, shoulder_angles[:, 0], shoulder_angles[:, 1],
               shoulder_angles[:, 2])
    uses = (None, None, raised, None, raised)
    sums = sums or [RangeSums()] * len(ANGLE_NAMES)
    return [before.add(values, use)
            for before, values, use in zip(sums, columns, uses, strict=True)]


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
    return summed_ranges(arm_range_sums(elbow_flexion, forearm_rotation, shoulder_angles,
                                        min_elevation=min_elevation))


def summed_ranges(sums: list[RangeSums]) -> list[AngleRange]:
    """The :class:`AngleRange` of each of :func:`arm_range_sums`'s five sums."""
    return [total.range(name) for total, name in zip(sums, ANGLE_NAMES, strict=True)]


def ranges_record(ranges: list[AngleRange]) -> dict:
    """``ranges`` as a JSON sidecar holds them: by angle, the least and greatest value and
    the range in deg (rounded to 0.1; None where no sample was used), and the samples."""
    def degrees(value: float):
        return round(float(np.rad2deg(value)), 1) if np.isfinite(value) else None

    return {r.angle: {"LeastDeg": degrees(r.minimum), "GreatestDeg": degrees(r.maximum),
                      "RangeDeg": degrees(r.extent), "Samples": r.samples} for r in ranges}
