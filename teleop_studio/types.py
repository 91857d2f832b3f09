"""Typed dataclasses at the seams between the simulation, the sensors and everything downstream.

Conventions: positions in metres, angles in radians, quaternions wxyz (see ``geometry`` for the one
conversion to pybullet's xyzw), transforms named ``T_<to>_<from>`` as 4x4 homogeneous matrices.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

ShapeKind = Literal["box", "cylinder", "sphere"]


@dataclass(frozen=True)
class ObjectSpec:
    """A rigid scene object made of one primitive shape.

    ``size_m``: box -> half extents (x, y, z); cylinder -> (radius, height) along its z axis;
    sphere -> (radius,). ``mass_kg == 0`` makes it static (tables, zone markers).
    """

    name: str
    shape: ShapeKind
    size_m: tuple[float, ...]
    rgba: tuple[float, float, float, float]
    position_m: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    mass_kg: float = 0.0
    collides: bool = True  # False for visual-only markers such as the target zone
    lateral_friction: float = 0.9


@dataclass(frozen=True)
class SensorSnapshot:
    """Everything a renderer needs to draw one instant of the world; cheap to copy across processes."""

    sim_time_s: float
    T_world_base: np.ndarray  # (4, 4) robot base in the world
    joint_positions: dict[str, float]  # every movable robot joint by URDF name
    object_poses: np.ndarray  # (N, 7): position xyz (m) then quaternion wxyz, in ObjectSpec order


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole model, pixels; the optical frame is x right, y down, z forward."""

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    near_m: float
    far_m: float


@dataclass(frozen=True)
class PointCloud:
    """Coloured points in the robot's base frame."""

    points_base_m: np.ndarray  # (N, 3) float32
    colors_rgb: np.ndarray  # (N, 3) uint8
    sim_time_s: float


@dataclass(frozen=True)
class SensorFrame:
    """One set of sensor outputs for one snapshot."""

    sim_time_s: float
    head_cloud: PointCloud | None = None
    head_depth_m: np.ndarray | None = None  # (H, W) float32, 0 where invalid (after the Kinect model)
    wrist_rgb: dict[str, np.ndarray] = field(default_factory=dict)  # side -> (H, W, 3) uint8
    render_ms: dict[str, float] = field(default_factory=dict)  # stage name -> milliseconds


@dataclass(frozen=True)
class ArmCommand:
    """What the control stack asks of one arm: 7 joint targets and the gripper."""

    side: Literal["left", "right"]
    q_target_rad: np.ndarray  # (7,) shoulder to wrist, ArmSpec.joint_names order
    gripper_closed: bool


@dataclass(frozen=True)
class ArmState:
    """Measured state of one arm."""

    q_rad: np.ndarray  # (7,)
    dq_rad_s: np.ndarray  # (7,)
    T_base_ee: np.ndarray  # (4, 4) tool tip between the fingers, in the robot base frame
    gripper_opening_m: float  # driven finger travel, 0 = closed
    gripper_closed_cmd: bool
    holding: str | None  # name of the object held by the grasp, if any


@dataclass(frozen=True)
class RobotState:
    """Measured state of the whole robot at one simulation instant."""

    sim_time_s: float
    arms: dict[Literal["left", "right"], ArmState]


OperatorSourceName = Literal["webxr", "replay", "gizmo", "scripted"]
HAND_JOINT_COUNT = 25  # WebXR Hand Input order (wrist, thumb-metacarpal, ..., pinky-finger-tip)


@dataclass(frozen=True)
class Pose:
    """A rigid pose: position (3,) in metres and a unit quaternion (4,) wxyz."""

    position_m: np.ndarray
    quat_wxyz: np.ndarray


@dataclass(frozen=True)
class ControllerInput:
    """One hand's input: the grip pose, the analogue buttons, the rest, optional tracked hand joints."""

    grip: Pose  # controller grip space (or the wrist joint for tracked hands)
    trigger: float  # 0..1; closes the gripper
    squeeze: float  # 0..1; the deadman/clutch ("grip held")
    buttons: tuple[bool, ...] = ()  # WebXR gamepad.buttons[i].pressed
    axes: tuple[float, ...] = ()  # WebXR gamepad.axes
    hand_joints: np.ndarray | None = None  # (25, 7): position xyz (m) + quaternion wxyz per joint


@dataclass(frozen=True)
class OperatorFrame:
    """One timestamped sample of what the operator does; every source produces exactly this.

    All poses are in the *operator frame*: the tracking space re-expressed ROS-style (x forward, y left,
    z up, metres, right-handed), whatever the device's own convention. ``teleop_studio.operators.frames``
    holds the one conversion per device convention.
    """

    t_s: float  # time.monotonic() when the sample was taken or received on this machine
    sequence: int
    source: OperatorSourceName
    head: Pose
    left: ControllerInput | None = None
    right: ControllerInput | None = None
