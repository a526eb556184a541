"""Simulator of a two-segment arm with a moving shoulder, two IMUs and an optical reference.

See :mod:`armtrack.simulate.arm` for frames and pose parameters, :mod:`.sensors` for the IMU
error model, :mod:`.optical` for the marker set, :mod:`.realism` for what real people and
sensors add, and :mod:`.session` for whole sessions.
"""

from .arm import ArmGeometry, SensorMount, arm_state
from .optical import MARKERS, OpticalSettings
from .realism import EFFECTS, Realism
from .sensors import ChannelErrors, ImuErrorModel, earth_field
from .session import (
    Session,
    demo_subjects,
    make_demo,
    random_geometry,
    simulate_task,
    truth_path,
    write_session,
)
from .tasks import TASKS, TRACING, TracingError, task_trajectory

__all__ = ["ArmGeometry", "SensorMount", "arm_state", "MARKERS", "OpticalSettings",
           "ChannelErrors", "ImuErrorModel", "earth_field", "Session", "demo_subjects",
           "make_demo", "random_geometry",
           "simulate_task", "truth_path", "write_session", "TASKS", "TRACING",
           "TracingError", "task_trajectory", "EFFECTS", "Realism"]
