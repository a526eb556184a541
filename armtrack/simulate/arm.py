"""A two-segment right arm with a translating shoulder: geometry and exact kinematics.

Frames (the package conventions, :mod:`armtrack`): world ENU, z up.  The subject frame is
the world turned about z
by the subject's ``facing`` angle: x lateral (right), y anterior, z up.  Each segment frame
has x along the segment pointing distally; in the start pose (arm hanging, forearm neutral)
y is anterior and z lateral.  A sensor frame is its segment frame rolled about x by the
sensor's ``roll``; its z axis is the outward normal of the skin it sits on.

Pose parameters (columns of a pose trajectory, rad and m):

``plane``, ``elevation``, ``axial``
    upper arm ``R = Rz(facing) Rz(plane) Ry(-elevation) Rz(-plane) R0 Rx(axial)``: the arm is
    raised by ``elevation`` towards the horizontal direction ``plane`` (0 lateral, 90 deg
    anterior), then turned by ``axial`` about its own axis.  In ISB terms (Wu et al. 2005,
    humerus Y-X-Y against the thorax) this is plane of elevation ``plane``, elevation
    ``elevation`` (ISB writes the second angle as ``-elevation``) and axial rotation
    ``-(plane + axial)``.
``flexion``, ``pronation``
    forearm ``R_fa = R_ua Rz(flexion) Rx(pronation)``: a hinge about the upper arm's lateral
    axis, then rotation about the forearm's own axis.  With a carrying angle ``c``
    (:attr:`ArmGeometry.carrying_angle`) the hinge's axis is oblique to both bones, as a
    real elbow's is: ``R_fa = R_ua Ry(-k c) Rz(flexion) Ry(-(1 - k) c) Rx(pronation)``, with
    ``k`` :data:`CARRYING_AXIS_SHARE`; the straight arm's forearm then leans ``c`` laterally
    (valgus), and the lean fades with flexion to a slight varus at full flexion (Van Roy et
    al. 2005).
``shoulder_x``, ``shoulder_y``, ``shoulder_z``
    shoulder (humeral head centre) displacement from its start, subject frame, m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armtrack.core.rotations import elementary_rotation

from .chain import ChainState, Joint, chain_state, point_acceleration
from .profiles import Trajectory

POSE_CHANNELS = ("plane", "elevation", "axial", "flexion", "pronation",
                 "shoulder_x", "shoulder_y", "shoulder_z")
GRAVITY = 9.81  # m/s^2, world z up (the package conventions)
#: segment frame in the start pose, world_from_segment when facing = 0
START_POSE = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
#: the share of a carrying angle by which the flexion axis leans off the humerus's normal
#: (the rest off the forearm's): a little over half, so that the valgus of the straight arm
#: turns into the slight varus Van Roy et al. (2005) measured at full flexion
CARRYING_AXIS_SHARE = 0.55


@dataclass
class SensorMount:
    """Where an IMU sits on its segment.

    Attributes
    ----------
    distance_from_joint : float
        Distance along the segment from the distal joint (elbow or wrist), m.
    skin_radius : float
        Distance from the segment's long axis to the sensor, along the sensor's z axis, m.
    roll : float
        Rotation of the sensor about the segment axis, rad (unknown to the tracker).
    tilt : tuple of float
        Rotations of the sensor about its own y and z axes after the roll, rad: how far a
        strap leaves its x axis off the bone (0, 0 for an exact strap).
    """

    distance_from_joint: float = 0.02
    skin_radius: float = 0.04
    roll: float = 0.0
    tilt: tuple = (0.0, 0.0)

    def offset(self, segment_length: float) -> np.ndarray:
        """Sensor origin in the segment frame from the proximal joint, m, shape (3,)."""
        normal = elementary_rotation(0, self.roll) @ np.array([0.0, 0.0, 1.0])
        return np.array([segment_length - self.distance_from_joint, 0.0, 0.0]) + (
            self.skin_radius * normal)

    def segment_from_sensor(self) -> np.ndarray:
        """Rotation matrix (3, 3) ``segment_from_sensor``."""
        return (elementary_rotation(0, self.roll) @ elementary_rotation(1, self.tilt[0])
                @ elementary_rotation(2, self.tilt[1]))


@dataclass
class ArmGeometry:
    """Subject geometry.

    Attributes
    ----------
    upper_arm_length, forearm_length : float
        Shoulder to elbow and elbow to wrist centre, m.
    upper_arm_sensor, forearm_sensor : SensorMount
        Mounting of the two IMUs.
    facing : float
        Heading of the subject's anterior direction: the subject frame is ``Rz(facing)``
        of the world frame, rad.
    carrying_angle : float
        rad, the straight arm's valgus: the forearm's lateral lean off the upper arm's line
        (0: a hinge perpendicular to both bones; the module docstring).
    shoulder_height : float
        Height of the shoulder above the floor (seated tasks use a 0.75 m desk), m.
    """

    upper_arm_length: float = 0.30
    forearm_length: float = 0.26
    upper_arm_sensor: SensorMount | None = None
    forearm_sensor: SensorMount | None = None
    facing: float = 0.0
    shoulder_height: float = 1.05
    carrying_angle: float = 0.0

    def __post_init__(self):
        if self.upper_arm_sensor is None:
            self.upper_arm_sensor = SensorMount(skin_radius=0.045)
        if self.forearm_sensor is None:
            self.forearm_sensor = SensorMount(skin_radius=0.03)


@dataclass
class ArmState:
    """Exact arm kinematics at N instants, world frame with the start shoulder at the origin.

    Attributes
    ----------
    time : ndarray (N,)
        s.
    shoulder, elbow, wrist : ndarray (N, 3)
        Joint centres, m.
    shoulder_acceleration : ndarray (N, 3)
        m/s^2.
    upper_arm, forearm : ChainState
        Segment orientations (world_from_segment) with angular velocity and acceleration.
    upper_arm_sensor_position, forearm_sensor_position : ndarray (N, 3)
        m.
    upper_arm_sensor_acceleration, forearm_sensor_acceleration : ndarray (N, 3)
        Kinematic (not specific-force) acceleration, world frame, m/s^2.
    pose : ndarray (N, 8)
        Pose parameters, columns :data:`POSE_CHANNELS`.
    """

    time: np.ndarray
    shoulder: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray
    shoulder_acceleration: np.ndarray
    upper_arm: ChainState
    forearm: ChainState
    upper_arm_sensor_position: np.ndarray
    forearm_sensor_position: np.ndarray
    upper_arm_sensor_acceleration: np.ndarray
    forearm_sensor_acceleration: np.ndarray
    pose: np.ndarray


def arm_state(geometry: ArmGeometry, pose: Trajectory, time: np.ndarray) -> ArmState:
    """Evaluate the arm at ``time`` (s, shape (N,)) from a pose trajectory (8 channels)."""
    q, qd, qdd = pose(time, 0), pose(time, 1), pose(time, 2)
    n = len(time)

    def joint(axis, column, sign=1.0):
        return Joint(axis, sign * q[:, column], sign * qd[:, column], sign * qdd[:, column])

    facing = elementary_rotation(2, geometry.facing)
    upper_arm = chain_state(n, [facing, joint(2, 0), joint(1, 1, -1.0), joint(2, 0, -1.0),
                                START_POSE, joint(0, 2)])
    carrying = geometry.carrying_angle
    hinge = ([joint(2, 3)] if carrying == 0.0 else  # the oblique hinge of a real elbow
             [elementary_rotation(1, -CARRYING_AXIS_SHARE * carrying), joint(2, 3),
              elementary_rotation(1, -(1.0 - CARRYING_AXIS_SHARE) * carrying)])
    forearm = chain_state(n, [*hinge, joint(0, 4)], start=upper_arm)

    shoulder = q[:, 5:8] @ facing.T
    shoulder_acc = qdd[:, 5:8] @ facing.T
    upper_axis = upper_arm.rotation[:, :, 0] * geometry.upper_arm_length
    elbow = shoulder + upper_axis
    elbow_acc = shoulder_acc + point_acceleration(upper_arm, upper_axis)
    wrist = elbow + forearm.rotation[:, :, 0] * geometry.forearm_length

    r_ua = upper_arm.rotation @ geometry.upper_arm_sensor.offset(geometry.upper_arm_length)
    r_fa = forearm.rotation @ geometry.forearm_sensor.offset(geometry.forearm_length)
    return ArmState(
        time=np.asarray(time, dtype=float),
        shoulder=shoulder, elbow=elbow, wrist=wrist, shoulder_acceleration=shoulder_acc,
        upper_arm=upper_arm, forearm=forearm,
        upper_arm_sensor_position=shoulder + r_ua,
        forearm_sensor_position=elbow + r_fa,
        upper_arm_sensor_acceleration=shoulder_acc + point_acceleration(upper_arm, r_ua),
        forearm_sensor_acceleration=elbow_acc + point_acceleration(forearm, r_fa),
        pose=q,
    )


def flexion_axis_in_upper_arm(geometry: ArmGeometry) -> np.ndarray:
    """The elbow's hinge axis (3,), unit, upper-arm segment frame: z, leaned by the
    carrying angle's share :data:`CARRYING_AXIS_SHARE` about y (the module docstring)."""
    return elementary_rotation(1, -CARRYING_AXIS_SHARE * geometry.carrying_angle) @ np.array(
        [0.0, 0.0, 1.0])


def elbow_angles(state: ArmState) -> tuple[np.ndarray, np.ndarray]:
    """Elbow flexion and forearm rotation as the project defines them (SPEC), rad (N,) each:
    the angle between the segments' long axes, and the twist about the forearm's axis of
    its rotation from the upper arm (swing-twist), unwrapped.  On a hinge perpendicular to
    both bones these are the ``flexion`` and ``pronation`` pose parameters (for flexion
    that is not negative); with a carrying angle they are not (the straight arm reads the
    carrying angle of flexion)."""
    if state.pose.shape[0] and np.all(state.pose[:, 3] >= 0.0) and _is_hinge(state):
        return state.pose[:, 3].copy(), state.pose[:, 4].copy()
    upper, fore = state.upper_arm.rotation, state.forearm.rotation
    flexion = np.arccos(np.clip(np.sum(upper[:, :, 0] * fore[:, :, 0], axis=1), -1.0, 1.0))
    relative = np.einsum("nji,njk->nik", upper, fore)  # upper_arm_from_forearm
    # the twist about x of a rotation matrix R: its quaternion's x and scalar parts are
    # proportional to R[2,1] - R[1,2] and 1 + trace(R)
    twist = 2.0 * np.arctan2(relative[:, 2, 1] - relative[:, 1, 2],
                             1.0 + np.trace(relative, axis1=1, axis2=2))
    return flexion, np.unwrap(twist)


def _is_hinge(state: ArmState) -> bool:
    """Whether the forearm's long axis stays perpendicular to the upper arm's z (a hinge
    perpendicular to both bones), to rounding."""
    across = np.sum(state.upper_arm.rotation[:, :, 2] * state.forearm.rotation[:, :, 0],
                    axis=1)
    return bool(np.all(np.abs(across) < 1e-12))


def isb_shoulder_angles(pose: np.ndarray) -> np.ndarray:
    """ISB humerus angles (plane of elevation, elevation, axial rotation), rad, (N, 3).

    Closed form from the pose parameters (see the module docstring); elevation is reported
    positive when the arm is raised.
    """
    plane, elevation, axial = pose[:, 0], pose[:, 1], pose[:, 2]
    return np.column_stack([plane, elevation, -(plane + axial)])
