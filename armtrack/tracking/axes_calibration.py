"""The elbow's axes fitted on a calibration recording, for the recordings made after it with
the same mounting, saved as JSON.

A recording shows the forearm's long axis (the pronation axis) only where the forearm
rotates: reaching and drawing leave it at the strap's direction, up to 5 deg off the bone,
which shifts elbow flexion by a constant.  A short calibration recording at the start of a
visit (the forearm rotated a few times with the elbow flexed, as the forearm rotation test
does) fixes it, and the visit's other recordings, made before the straps are touched, take
it (:func:`armtrack.tracking.elbow_axes.calibrated_elbow_axes`).  Functional calibration
so is common practice (Müller et al. 2017 fit the same two axes; Seel et al. 2014 the
hinge's).  The axes are in the sensors' own frames, so the calibration holds whatever the
recordings' poses, rates or headings, but not after a strap is moved or for another subject
or arm.

The upper arm's long axis within the flexion plane, the other half of a strap's flexion
offset, shows in neither; a second calibration recording, the shoulder's internal/external
rotation test, shows it (:mod:`armtrack.tracking.upper_arm_axis`), and the calibration then
carries it too.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from armtrack.core.errors import ArmtrackError
from armtrack.io import json_files
from armtrack.tracking.elbow_axes import ElbowAxes
from armtrack.tracking.upper_arm_axis import UpperArmAxis

AXES_FORMAT = "armtrack-elbow-axes/1"


@dataclass
class AxesCalibration:
    """The elbow's flexion and pronation axes in their sensors' frames, with provenance.

    Attributes
    ----------
    flexion_axis : list of float (3,)
        Unit vector, upper-arm sensor frame (a left arm's as tracked: mirrored,
        :mod:`armtrack.core.mirror`).
    pronation_axis : list of float (3,)
        Unit vector, forearm sensor frame, pointing distally.
    flexion_axis_covariance, pronation_axis_covariance : list (3, 3)
        rad^2, the fit's covariance of each axis (rank 2).
    side : str
        ``right`` or ``left``.
    subject : str or None
        Subject label of the calibration recording.
    source : str
        The calibration recording.
    sampling_frequency : float
        Hz of the calibration recording.
    samples : int
        Samples fitted.
    residual_deg : float
        RMS of the elbow's constraint with the fitted axes, deg.
    halves_disagree_deg : float
        Largest angle between the axes fitted on each half, deg.
    created : str
        ISO date and time.
    upper_arm_axis : list of float (3,) or None
        Unit vector, upper-arm sensor frame (mirrored for a left arm, as the flexion axis):
        the humerus's long axis, from a humeral rotation recording; None without one (the
        sensor's x axis is then taken).
    upper_arm_axis_sd_deg : float or None
        deg, its standard error.
    upper_arm_axis_source : str or None
        The humeral rotation recording.
    upper_arm_swing : float or None
        rad/s per rad/s, the swing of the upper arm that went with its rotation there and
        was taken out (:attr:`~armtrack.tracking.upper_arm_axis.UpperArmAxis.swing`).
    """

    flexion_axis: list
    pronation_axis: list
    flexion_axis_covariance: list
    pronation_axis_covariance: list
    side: str
    subject: str | None
    source: str
    sampling_frequency: float
    samples: int
    residual_deg: float
    halves_disagree_deg: float
    created: str = field(default_factory=lambda: datetime.now(timezone.utc).isoformat(
        timespec="seconds"))
    format: str = AXES_FORMAT
    upper_arm_axis: list | None = None
    upper_arm_axis_sd_deg: float | None = None
    upper_arm_axis_source: str | None = None
    upper_arm_swing: float | None = None

    @classmethod
    def of(cls, axes: ElbowAxes, *, side: str, subject: str | None, source: str,
           sampling_frequency: float) -> AxesCalibration:
        """The calibration of fitted axes (:class:`ElbowAxes` with covariances)."""
        return cls(flexion_axis=np.asarray(axes.flexion_axis, dtype=float).tolist(),
                   pronation_axis=np.asarray(axes.pronation_axis, dtype=float).tolist(),
                   flexion_axis_covariance=np.asarray(axes.flexion_axis_covariance).tolist(),
                   pronation_axis_covariance=np.asarray(
                       axes.pronation_axis_covariance).tolist(),
                   side=side, subject=subject, source=source,
                   sampling_frequency=float(sampling_frequency), samples=int(axes.samples),
                   residual_deg=float(np.rad2deg(axes.residual)),
                   halves_disagree_deg=float(np.rad2deg(axes.halves_disagree)))

    def prior(self) -> ElbowAxes:
        """The axes as the prior of a recording's fit (:class:`ElbowAxes`)."""
        return ElbowAxes(np.asarray(self.flexion_axis), np.asarray(self.pronation_axis),
                         0.0, 0.0, float(np.deg2rad(self.residual_deg)), self.samples,
                         flexion_axis_covariance=np.asarray(self.flexion_axis_covariance),
                         pronation_axis_covariance=np.asarray(self.pronation_axis_covariance),
                         origin="calibration",
                         upper_arm_axis=None if self.upper_arm_axis is None
                         else np.asarray(self.upper_arm_axis, dtype=float))

    def with_upper_arm_axis(self, found: UpperArmAxis, source: str) -> AxesCalibration:
        """This calibration with the upper arm's long axis found in ``source``."""
        return replace(self, upper_arm_axis=np.asarray(found.axis, dtype=float).tolist(),
                       upper_arm_axis_sd_deg=float(np.rad2deg(found.sd)),
                       upper_arm_axis_source=source, upper_arm_swing=float(found.swing))

    @property
    def axis_sd_deg(self) -> tuple[float, float]:
        """deg, the flexion and the pronation axis's standard errors in their least
        determined directions."""
        return tuple(float(np.rad2deg(np.sqrt(max(np.linalg.eigvalsh(np.asarray(c))[-1], 0.0))))
                     for c in (self.flexion_axis_covariance, self.pronation_axis_covariance))

    def save(self, path: str | Path) -> Path:
        return json_files.save_new(path, asdict(self))

    @classmethod
    def load(cls, path: str | Path) -> AxesCalibration:
        data = json_files.load(path, "axes calibration")
        if not isinstance(data, dict) or data.get("format") != AXES_FORMAT:
            raise ArmtrackError(path, f"not an armtrack axes calibration (format {AXES_FORMAT};"
                                " made by armtrack calibrate-axes)")
        try:
            calibration = cls(**data)
            check_axes(calibration)
        except (TypeError, ValueError) as exc:
            raise ArmtrackError(path, f"malformed axes calibration ({exc})") from None
        return calibration

    def check_applies(self, subject: str | None, side: str, source: str | Path) -> None:
        """Refuse a calibration of another subject or arm (another mounting)."""
        if self.subject and subject and self.subject != subject:
            raise ArmtrackError(source, f"the axes calibration is of sub-{self.subject}, the "
                                f"recording of sub-{subject}")
        if self.side != side:
            raise ArmtrackError(source, f"the axes calibration is of a {self.side} arm, the "
                                f"recording of a {side} arm")


def check_axes(calibration: AxesCalibration) -> None:
    """Raise ValueError unless both axes are finite unit 3-vectors and both covariances
    finite symmetric (3, 3) arrays, and the upper arm's axis, where there is one, a unit
    3-vector too."""
    axes = ("flexion_axis", "pronation_axis") + (
        ("upper_arm_axis",) if calibration.upper_arm_axis is not None else ())
    for name in axes:
        axis = np.asarray(getattr(calibration, name), dtype=float)
        if axis.shape != (3,) or not np.all(np.isfinite(axis)) or \
                not np.isclose(np.linalg.norm(axis), 1.0, atol=1e-6):
            raise ValueError(f"{name} is not a unit 3-vector")
    for name in ("flexion_axis", "pronation_axis"):
        covariance = np.asarray(getattr(calibration, f"{name}_covariance"), dtype=float)
        if covariance.shape != (3, 3) or not np.all(np.isfinite(covariance)) or \
                not np.allclose(covariance, covariance.T):
            raise ValueError(f"{name}_covariance is not a symmetric 3 x 3 array")
    if calibration.side not in ("right", "left"):
        raise ValueError(f"side {calibration.side!r} is not right or left")
