"""Teleop Studio: a browser workstation for VR teleoperation research with a simulated Baxter."""

from teleop_studio.errors import InvalidCommandError, RendererError, RobotDescriptionError, SceneError, TeleopError
from teleop_studio.types import ArmCommand, ArmState, ObjectSpec, PointCloud, RobotState, SensorFrame, SensorSnapshot

__all__ = [
    "ArmCommand",
    "ArmState",
    "InvalidCommandError",
    "ObjectSpec",
    "PointCloud",
    "RendererError",
    "RobotDescriptionError",
    "RobotState",
    "SceneError",
    "SensorFrame",
    "SensorSnapshot",
    "TeleopError",
]
__version__ = "0.1.0"
