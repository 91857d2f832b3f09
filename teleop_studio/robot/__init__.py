"""Baxter's description (URDF, SRDF, limits) and kinematics."""

from teleop_studio.robot.description import (
    ARM_SIDES,
    ArmSide,
    ArmSpec,
    BaxterDescription,
    find_baxter_urdf,
    load_baxter,
)
from teleop_studio.robot.interface import Robot
from teleop_studio.robot.kinematics import ArmKinematics, TreeKinematics, arm_kinematics

__all__ = [
    "ARM_SIDES",
    "ArmKinematics",
    "ArmSide",
    "ArmSpec",
    "BaxterDescription",
    "Robot",
    "TreeKinematics",
    "arm_kinematics",
    "find_baxter_urdf",
    "load_baxter",
]
