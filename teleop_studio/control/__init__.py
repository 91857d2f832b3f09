"""Control: the fixed-rate loop, the safety gate (the only door to the robot) and their instrumentation."""

from teleop_studio.control.loop import ControlLoop, LoopConfig, LoopConfigError, SteppedRobot
from teleop_studio.control.safety_gate import (
    GateConfig,
    GateConfigError,
    GateCounters,
    GateDecision,
    GateStatus,
    InputVerdict,
    SafetyGate,
)
from teleop_studio.control.status import ArmLoopStatus, LoopStatus
from teleop_studio.control.timing import LatencyStats, RateCounter, StageTimer, latency_stats

__all__ = [
    "ArmLoopStatus",
    "ControlLoop",
    "GateConfig",
    "GateConfigError",
    "GateCounters",
    "GateDecision",
    "GateStatus",
    "InputVerdict",
    "LatencyStats",
    "LoopConfig",
    "LoopConfigError",
    "LoopStatus",
    "RateCounter",
    "SafetyGate",
    "StageTimer",
    "SteppedRobot",
    "latency_stats",
]
