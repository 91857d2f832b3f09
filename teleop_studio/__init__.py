"""Teleop Studio: a browser workstation for VR teleoperation research with a simulated Baxter.

The light types and errors import eagerly; the heavy parts (pybullet, torch, viser) are re-exported lazily
from one explicit table, so ``import teleop_studio`` stays fast and every public name has one import path.
"""

from __future__ import annotations

import importlib
from typing import Any

from teleop_studio.errors import InvalidCommandError, RendererError, RobotDescriptionError, SceneError, TeleopError
from teleop_studio.types import (
    ArmCommand,
    ArmState,
    ControllerInput,
    ObjectSpec,
    OperatorFrame,
    PointCloud,
    Pose,
    RobotState,
    SensorFrame,
    SensorSnapshot,
)

_LAZY: dict[str, str] = {
    "SimWorld": "teleop_studio.sim.world",
    "make_scene": "teleop_studio.sim.scenes",
    "PickPlaceScorer": "teleop_studio.sim.scoring",
    "load_baxter": "teleop_studio.robot.description",
    "ArmKinematics": "teleop_studio.robot.kinematics",
    "arm_kinematics": "teleop_studio.robot.kinematics",
    "solve_ik": "teleop_studio.robot.ik",
    "SensorRig": "teleop_studio.sensors",
    "SensorRigConfig": "teleop_studio.sensors",
    "ControlLoop": "teleop_studio.control.loop",
    "LoopConfig": "teleop_studio.control.loop",
    "LoopStatus": "teleop_studio.control.status",
    "SafetyGate": "teleop_studio.control.safety_gate",
    "GateConfig": "teleop_studio.control.safety_gate",
    "Retargeter": "teleop_studio.models.retargeter",
    "make_retargeter": "teleop_studio.models.registry",
    "OperatorSource": "teleop_studio.operators.source",
    "SlotSource": "teleop_studio.operators.source",
    "ReplaySource": "teleop_studio.operators.replay",
    "load_vr_tracking_csv": "teleop_studio.operators.replay",
    "GizmoSource": "teleop_studio.operators.gizmo",
    "WebXRGateway": "teleop_studio.operators.webxr_gateway",
    "WebXRGatewayConfig": "teleop_studio.operators.webxr_gateway",
    "HeadsetStatus": "teleop_studio.operators.webxr_gateway",
    "DemoWriter": "teleop_studio.data",
    "DemoReader": "teleop_studio.data",
    "Recorder": "teleop_studio.data",
    "RecordingMetadata": "teleop_studio.data",
    "RecordingError": "teleop_studio.data",
    "generate_correspondence": "teleop_studio.data.synthetic_correspondence",
    "load_session_mcap": "teleop_studio.data.synthetic_mcap",
    "load_mcap_directory": "teleop_studio.data.synthetic_mcap",
    "RecordedFramesSource": "teleop_studio.operators.recorded",
    "Studio": "teleop_studio.serve",
    "ServeConfig": "teleop_studio.serve",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'teleop_studio' has no attribute {name!r}")


__all__ = [
    "ArmCommand",
    "ArmState",
    "ControllerInput",
    "InvalidCommandError",
    "ObjectSpec",
    "OperatorFrame",
    "PointCloud",
    "Pose",
    "RendererError",
    "RobotDescriptionError",
    "RobotState",
    "SceneError",
    "SensorFrame",
    "SensorSnapshot",
    "TeleopError",
    *_LAZY,
]
__version__ = "0.1.0"
