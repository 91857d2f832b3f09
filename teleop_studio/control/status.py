"""What the console shows about the control loop: one frozen snapshot per tick."""

from __future__ import annotations

from dataclasses import dataclass, field

from teleop_studio.control.safety_gate import GateCounters, GateStatus
from teleop_studio.control.timing import LatencyStats
from teleop_studio.robot.description import ArmSide


@dataclass(frozen=True)
class ArmLoopStatus:
    status: GateStatus
    reason: str
    deadman_held: bool
    counters: GateCounters


@dataclass(frozen=True)
class LoopStatus:
    tick: int
    sim_time_s: float
    source: str
    retargeter: str
    estop: bool
    arms: dict[ArmSide, ArmLoopStatus]
    input_rate_hz: float
    input_age_ms: float | None  # None before the first frame
    loop_rate_hz: float
    stage_ms: dict[str, LatencyStats] = field(default_factory=dict)  # rolling median/p99 per named stage
    input_to_command_ms: LatencyStats | None = None
    dropped_physics_steps: int = 0  # steps skipped because the loop fell behind wall time
