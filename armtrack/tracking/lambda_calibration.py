"""A fitted λ of the paper's shoulder estimator, with its provenance, saved as JSON."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from armtrack.core.errors import ArmtrackError
from armtrack.io import json_files

LAMBDA_FORMAT = "armtrack-lambda/2"
#: formats whose λ came from another reading of the paper (double integrals from the start)
OLD_FORMATS = ("armtrack-lambda/1",)


@dataclass
class LambdaCalibration:
    """λ of the paper's shoulder estimator, with its provenance.

    Attributes
    ----------
    lam : list of float
        ``[λ11, λ22, λ33]`` (dimensionless).
    degree : int
        Polynomial degree of the regression.
    residual_rms : list of float
        Per axis, RMS of ``dSa/dt - λ dSb/dt`` over the calibration, m/s.
    source, subject : str
        Calibration file and its subject label.
    sampling_frequency : float
        Hz of the calibration recording.
    repetitions : int
        Movement repetitions counted in it.
    upper_arm_length, forearm_length : float
        m, as used for the fit.
    orientation_method : str
        Tracking method whose orientations made ``Sa`` and ``Sb``.
    gyro_reading, integral_reading : str
        The readings of the paper it was fitted with (:class:`zhou2008.PaperReading`).
    created : str
        ISO date and time.
    """

    lam: list
    degree: int
    residual_rms: list
    source: str
    subject: str | None
    sampling_frequency: float
    repetitions: int
    upper_arm_length: float
    forearm_length: float
    orientation_method: str = "zhou2008"
    gyro_reading: str = "rest-offset"
    integral_reading: str = "still-windows-highpass"
    created: str = field(default_factory=lambda: datetime.now(timezone.utc).isoformat(
        timespec="seconds"))
    format: str = LAMBDA_FORMAT

    def save(self, path: str | Path) -> Path:
        return json_files.save_new(path, asdict(self))

    @classmethod
    def load(cls, path: str | Path) -> LambdaCalibration:
        data = json_files.load(path, "λ calibration")
        if isinstance(data, dict) and data.get("format") in OLD_FORMATS:
            raise ArmtrackError(path, f"λ calibration of an older armtrack ({data['format']}, "
                                "double integrals from the start); run calibrate-lambda again")
        if not isinstance(data, dict) or data.get("format") != LAMBDA_FORMAT:
            raise ArmtrackError(path, f"not an armtrack λ calibration (format {LAMBDA_FORMAT})")
        try:
            return cls(**data)
        except TypeError as exc:
            raise ArmtrackError(path, f"malformed λ calibration ({exc})") from None

    def check_applies(self, subject: str | None, fs: float, source: str | Path) -> None:
        """Refuse a calibration from another subject or sampling rate."""
        if self.subject and subject and self.subject != subject:
            raise ArmtrackError(source, f"λ calibration is for sub-{self.subject}, the "
                                f"recording is sub-{subject}")
        if not np.isclose(self.sampling_frequency, fs):
            raise ArmtrackError(source, f"λ calibration was made at {self.sampling_frequency:g} "
                                f"Hz, the recording is {fs:g} Hz")
