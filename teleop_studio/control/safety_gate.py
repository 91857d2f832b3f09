"""The safety gate: the only door between operator input and the robot.

Two checks per control pass, because validation must happen before retargeting and clamping after it:

1. :meth:`SafetyGate.admit` judges the operator frame per arm: e-stop, missing input, a stale stream
   (older than 250 ms), implausible samples (non-finite, unnormalized quaternions, jumps of more than 5 cm
   or 35 degrees between consecutive samples of the same tracked device), and the deadman (squeeze held).
2. :meth:`SafetyGate.decide` turns the retargeter's proposal (only for admitted arms) into the command that
   is safe to send: targets clamped to the joint limits and, per pass, to the velocity limits times the
   time since the last command (at most one control period).

Holding means "keep commanding the last safe target", never "go somewhere": the first hold of an arm uses
its measured joints. Every outcome is a :class:`GateDecision` whose command is asserted finite and within
limits. The e-stop latches until a person calls :meth:`reset_estop`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from teleop_studio.errors import TeleopError
from teleop_studio.geometry import quat_angle_between_rad
from teleop_studio.robot.description import ARM_SIDES, ArmSide, ArmSpec, BaxterDescription, load_baxter
from teleop_studio.types import ArmCommand, ArmState, ControllerInput, OperatorFrame, Pose

GateStatus = Literal["active", "hold_deadman", "hold_stale", "hold_rejected", "hold_no_input", "hold_paused", "estop"]
_TRACKED = ("head", "left", "right")


class GateConfigError(TeleopError, ValueError):
    """A safety-gate threshold is missing, non-finite or of the wrong sign."""


@dataclass(frozen=True)
class GateConfig:
    control_period_s: float = 1.0 / 120.0
    stale_after_s: float = 0.25
    max_jump_m: float = 0.05
    max_jump_rad: float = math.radians(35.0)
    quat_norm_tolerance: float = 1e-3
    deadman_threshold: float = 0.5  # squeeze above this counts as "held"
    velocity_fraction: float = 1.0  # of the URDF velocity limits; lower it for cautious sessions

    def __post_init__(self) -> None:
        for name in ("control_period_s", "stale_after_s", "max_jump_m", "max_jump_rad", "quat_norm_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise GateConfigError(f"GateConfig.{name} must be a positive finite number, got {value!r}")
        if not 0.0 < self.velocity_fraction <= 1.0:
            raise GateConfigError(f"GateConfig.velocity_fraction must be in (0, 1], got {self.velocity_fraction!r}")
        if not 0.0 < self.deadman_threshold < 1.0:
            raise GateConfigError(f"GateConfig.deadman_threshold must be in (0, 1), got {self.deadman_threshold!r}")


@dataclass(frozen=True)
class InputVerdict:
    """What :meth:`SafetyGate.admit` says about one arm's input: retarget only when ``status == "active"``."""

    status: GateStatus
    reason: str

    @property
    def admitted(self) -> bool:
        return self.status == "active"


@dataclass(frozen=True)
class GateCounters:
    rejected_samples: int = 0  # operator samples refused as implausible (per arm, head counts for both)
    rejected_proposals: int = 0  # retargeter outputs refused (non-finite or mis-shaped)
    position_clamps: int = 0  # commands with a joint pulled back inside its limits
    velocity_clamps: int = 0  # commands with a joint step shortened to the velocity limit
    stale_holds: int = 0  # passes held because the stream was older than the stale threshold


@dataclass(frozen=True)
class GateDecision:
    side: ArmSide
    status: GateStatus
    reason: str
    command: ArmCommand  # always finite and within the joint limits
    counters: GateCounters


def _pose_problem(name: str, pose: Pose, tolerance: float) -> str | None:
    p = np.asarray(pose.position_m, dtype=np.float64)
    q = np.asarray(pose.quat_wxyz, dtype=np.float64)
    if p.shape != (3,) or q.shape != (4,):
        return f"{name} pose has shapes {p.shape}/{q.shape}, expected (3,)/(4,)"
    if not (np.isfinite(p).all() and np.isfinite(q).all()):
        return f"{name} pose is not finite (NaN or inf)"
    with np.errstate(over="ignore"):  # huge finite garbage overflows to inf, which is then refused
        norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > tolerance:
        return f"{name} quaternion is not unit length (norm {norm:.4f}, tolerance {tolerance:g})"
    return None


def _controller_problem(name: str, ctrl: ControllerInput, tolerance: float) -> str | None:
    problem = _pose_problem(name, ctrl.grip, tolerance)
    if problem:
        return problem
    for button in ("trigger", "squeeze"):
        value = getattr(ctrl, button)
        if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value)):
            return f"{name} {button} value {value!r} is not a finite number"
    return None


class SafetyGate:
    """Per-arm input judgement, clamping and the latched e-stop. Owned by the control loop's thread."""

    def __init__(self, config: GateConfig | None = None, description: BaxterDescription | None = None):
        self.config = config or GateConfig()
        description = description or load_baxter()
        self.specs: dict[ArmSide, ArmSpec] = {side: description.arm(side) for side in ARM_SIDES}
        self._estop_reason: str | None = None
        self._pause_reason: str | None = None
        self._last_frame: OperatorFrame | None = None
        self._last_sample_problems: dict[str, str | None] = {}
        self._previous_poses: dict[str, Pose] = {}
        self._last_q: dict[ArmSide, np.ndarray] = {}
        self._last_gripper: dict[ArmSide, bool] = {}
        self._last_command_t: dict[ArmSide, float] = {}
        self._counters: dict[ArmSide, GateCounters] = {side: GateCounters() for side in ARM_SIDES}

    # -- e-stop -------------------------------------------------------------------------------------------
    def estop(self, reason: str = "e-stop pressed") -> None:
        """Latch the e-stop: every arm holds where it *is* (measured joints) until :meth:`reset_estop`.

        Holding the last command instead would let an arm with tracking error keep moving after the stop.
        """
        if self._estop_reason is None:
            self._estop_reason = reason
            for side in ARM_SIDES:
                self._last_q.pop(side, None)

    def reset_estop(self) -> None:
        """Clear the e-stop; only a person should call this (the console's reset button)."""
        self._estop_reason = None

    @property
    def estopped(self) -> bool:
        return self._estop_reason is not None

    # -- pause ------------------------------------------------------------------------------------------------
    def pause(self, reason: str) -> None:
        """Hold every arm, whatever the operator does, until :meth:`resume` (e.g. a trial's countdown: the arm
        waits at its start pose for the start signal). Unlike the e-stop it is not latched for a person."""
        self._pause_reason = reason

    def resume(self) -> None:
        self._pause_reason = None

    @property
    def paused(self) -> bool:
        return self._pause_reason is not None

    def counters(self, side: ArmSide) -> GateCounters:
        return self._counters[side]

    def forget_command(self, side: ArmSide | None = None) -> None:
        """Drop the remembered targets (after a scene reset teleports the arms) so the next hold uses the
        measured joints instead of pulling the arm back to where it was."""
        for s in ARM_SIDES if side is None else (side,):
            self._last_q.pop(s, None)
            self._last_command_t.pop(s, None)
            self._last_gripper.pop(s, None)  # a reset opens the grippers; don't re-close them

    # -- stage 1: the operator frame ----------------------------------------------------------------------
    def admit(
        self, frame: OperatorFrame | None, now_s: float, needs: Mapping[ArmSide, tuple[str, ...]] | None = None
    ) -> dict[ArmSide, InputVerdict]:
        """Judge ``frame`` for each arm at time ``now_s`` (the clock that stamped ``frame.t_s``).

        ``needs`` names the tracked devices each arm's retargeter reads (default: the head and that arm's
        controller); a correspondence model reads both controllers, so a missing or rejected *other* hand
        holds the arm too, instead of reaching the model."""
        if self._estop_reason is not None:
            return {
                s: InputVerdict("estop", f"e-stop latched ({self._estop_reason}); reset to resume") for s in ARM_SIDES
            }
        if self._pause_reason is not None:
            return {s: InputVerdict("hold_paused", self._pause_reason) for s in ARM_SIDES}
        if frame is None:
            return {s: InputVerdict("hold_no_input", "no operator input yet") for s in ARM_SIDES}
        problems = self._sample_problems(frame)
        age_s = now_s - frame.t_s
        verdicts: dict[ArmSide, InputVerdict] = {}
        for side in ARM_SIDES:
            ctrl: ControllerInput | None = getattr(frame, side)
            needed = needs.get(side, ("head", side)) if needs else ("head", side)
            problem = next((problems[n] for n in ("head", side, *needed) if problems.get(n)), None)
            missing = [n for n in needed if n != "head" and getattr(frame, n) is None]
            if ctrl is None:
                verdicts[side] = InputVerdict("hold_no_input", f"no {side} controller in the stream")
            elif missing:
                verdicts[side] = InputVerdict(
                    "hold_no_input", f"no {missing[0]} controller in the stream; the {side} arm's retargeter needs it"
                )
            elif not math.isfinite(age_s) or age_s > self.config.stale_after_s:
                self._bump(side, stale_holds=1)
                verdicts[side] = InputVerdict(
                    "hold_stale",
                    f"operator stream is stale ({age_s * 1e3:.0f} ms old > {self.config.stale_after_s * 1e3:.0f} ms); "
                    "check the headset connection",
                )
            elif problem:
                verdicts[side] = InputVerdict("hold_rejected", f"sample rejected: {problem}")
            elif ctrl.squeeze <= self.config.deadman_threshold:
                verdicts[side] = InputVerdict("hold_deadman", f"deadman released ({side} squeeze {ctrl.squeeze:.2f})")
            else:
                verdicts[side] = InputVerdict("active", "following the operator")
        return verdicts

    def _sample_problems(self, frame: OperatorFrame) -> dict[str, str | None]:
        """Problems per tracked device; computed once per new sample, so re-reading a frame is free and a
        sample is never compared with itself (identity, not ``sequence``: a new source restarts numbering)."""
        if frame is self._last_frame:
            return self._last_sample_problems
        tol = self.config.quat_norm_tolerance
        problems: dict[str, str | None] = {}
        for name in _TRACKED:
            if name == "head":
                pose: Pose | None = frame.head
                problem = _pose_problem("head", frame.head, tol)
            else:
                ctrl = getattr(frame, name)
                pose = None if ctrl is None else ctrl.grip
                problem = None if ctrl is None else _controller_problem(f"{name} hand", ctrl, tol)
            if pose is None:
                self._previous_poses.pop(name, None)
                continue
            if problem is None:
                problem = self._jump_problem(name, pose)
                # Consecutive *received* samples are compared, so a one-sample glitch costs two samples and
                # a genuine re-centering recovers instead of locking the arm forever.
                self._previous_poses[name] = pose
            else:
                self._previous_poses.pop(name, None)
            problems[name] = problem
        for side in ARM_SIDES:
            if problems.get("head") or problems.get(side):
                self._bump(side, rejected_samples=1)
        self._last_frame = frame
        self._last_sample_problems = problems
        return problems

    def _jump_problem(self, name: str, pose: Pose) -> str | None:
        previous = self._previous_poses.get(name)
        if previous is None:
            return None
        with np.errstate(over="ignore", invalid="ignore"):
            jump_m = float(np.linalg.norm(np.asarray(pose.position_m) - np.asarray(previous.position_m)))
        if not math.isfinite(jump_m):
            return f"{name} position is out of any plausible range"
        if jump_m > self.config.max_jump_m:
            return f"{name} jumped {jump_m * 100:.1f} cm in one sample (limit {self.config.max_jump_m * 100:.0f} cm)"
        jump_rad = float(quat_angle_between_rad(pose.quat_wxyz, previous.quat_wxyz))
        if jump_rad > self.config.max_jump_rad:
            return (
                f"{name} rotated {math.degrees(jump_rad):.0f} deg in one sample "
                f"(limit {math.degrees(self.config.max_jump_rad):.0f} deg)"
            )
        return None

    # -- stage 2: the command -----------------------------------------------------------------------------
    def decide(
        self,
        side: ArmSide,
        verdict: InputVerdict,
        arm: ArmState,
        now_s: float,
        q_proposed_rad: np.ndarray | None = None,
        gripper_closed: bool | None = None,
    ) -> GateDecision:
        """The command that is safe to send for ``side``; proposals are only used for admitted arms."""
        spec = self.specs[side]
        q_hold = self._hold_target(side, arm)
        status, reason = verdict.status, verdict.reason
        q_next = q_hold
        gripper = self._last_gripper.get(side, bool(arm.gripper_closed_cmd))
        if verdict.admitted:
            q_prop = np.asarray(q_proposed_rad, dtype=np.float64) if q_proposed_rad is not None else None
            if q_prop is None or q_prop.shape != (7,) or not np.isfinite(q_prop).all():
                shape = None if q_prop is None else q_prop.shape
                self._bump(side, rejected_proposals=1)
                status, reason = "hold_rejected", f"retargeter proposal refused (missing, non-finite or shape {shape})"
            else:
                q_next, reason = self._clamped(side, spec, q_prop, q_hold, now_s, reason)
                gripper = bool(gripper_closed) if gripper_closed is not None else gripper
        q_next = np.clip(q_next, spec.lower_rad, spec.upper_rad)  # (7,)
        assert q_next.shape == (7,) and np.isfinite(q_next).all()
        assert (q_next >= spec.lower_rad).all() and (q_next <= spec.upper_rad).all()
        self._last_q[side] = q_next
        self._last_gripper[side] = gripper
        self._last_command_t[side] = now_s
        command = ArmCommand(side=side, q_target_rad=q_next.copy(), gripper_closed=gripper)
        return GateDecision(side, status, reason, command, self._counters[side])

    def _hold_target(self, side: ArmSide, arm: ArmState) -> np.ndarray:
        spec = self.specs[side]
        if side in self._last_q:
            return self._last_q[side]
        q = np.asarray(arm.q_rad, dtype=np.float64)
        if q.shape != (7,) or not np.isfinite(q).all():
            q = spec.neutral_rad  # a broken measurement must not become a target
        return np.clip(q, spec.lower_rad, spec.upper_rad)

    def _clamped(
        self, side: ArmSide, spec: ArmSpec, q_prop: np.ndarray, q_last: np.ndarray, now_s: float, reason: str
    ) -> tuple[np.ndarray, str]:
        q_in_limits = np.clip(q_prop, spec.lower_rad, spec.upper_rad)  # (7,)
        notes = []
        if not np.array_equal(q_in_limits, q_prop):
            self._bump(side, position_clamps=1)
            notes.append("clamped to joint limits")
        period = self.config.control_period_s
        elapsed = now_s - self._last_command_t.get(side, now_s - period)
        dt = period if not math.isfinite(elapsed) else min(max(elapsed, 0.0), period)
        max_step = spec.velocity_limit_rad_s * self.config.velocity_fraction * dt  # (7,)
        step = np.clip(q_in_limits - q_last, -max_step, max_step)
        if not np.array_equal(step, q_in_limits - q_last):
            self._bump(side, velocity_clamps=1)
            notes.append("step clamped to velocity limits")
        return q_last + step, reason + (f" ({', '.join(notes)})" if notes else "")

    def _bump(self, side: ArmSide, **increments: int) -> None:
        c = self._counters[side]
        self._counters[side] = replace(c, **{k: getattr(c, k) + v for k, v in increments.items()})
