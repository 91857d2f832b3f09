"""The referee of one pick-and-place trial (the correspondence seed's Table IV): it watches, it never moves.

A :class:`PickPlaceTrial` observes a :class:`~teleop_studio.sim.world.SimWorld` and the control loop's
per-tick safety-gate decisions. It never commands the robot: the operator drives, the gate decides, the
trial only keeps the clock and the score. Phases: ``ready`` (after :meth:`reset`) -> ``countdown``
(optional) -> ``running`` -> ``done``, with exactly one :data:`TrialOutcome` and a human-readable reason.

Threading: :meth:`reset` and :meth:`observe` touch the world, so they run on the thread that owns it (the
control loop's, e.g. from its ``on_tick`` hook). Every other thread reads :meth:`status`, :meth:`result` and
:meth:`events`, which return frozen snapshots taken under a lock.

Clock: simulated time (``world.sim_time_s``); in a live session it follows real time, headless it runs as
fast as physics allows, and the 60 s limit means 60 s of simulated time either way.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Literal, Protocol

import numpy as np

from teleop_studio.control.safety_gate import GateCounters, GateDecision
from teleop_studio.control.status import LoopStatus
from teleop_studio.errors import TeleopError
from teleop_studio.robot.description import ARM_SIDES, ArmSide
from teleop_studio.sim.scoring import PickPlaceScorer, PickPlaceStatus
from teleop_studio.sim.world import SimWorld
from teleop_studio.types import RobotState

TrialOutcome = Literal["success", "timeout", "dropped", "knocked_over", "estopped", "gave_up"]
TrialPhase = Literal["ready", "countdown", "running", "done"]


class LoopView(Protocol):
    """What the trial reads of a :class:`~teleop_studio.control.loop.ControlLoop`."""

    def status(self) -> LoopStatus | None: ...
    def last_decisions(self) -> dict[ArmSide, GateDecision]: ...
    def robot_state(self) -> RobotState: ...


TRIAL_OUTCOMES: tuple[TrialOutcome, ...] = ("success", "timeout", "dropped", "knocked_over", "estopped", "gave_up")
APPROACH_RADIUS_M = 0.06  # tip to box centre: the fingers are around or just above the box


class TrialError(TeleopError, ValueError):
    """A trial was configured impossibly or driven out of order (e.g. started before it was reset)."""


@dataclass(frozen=True)
class TrialConfig:
    """One trial: its limits, its randomization (by ``seed``) and the labels its result carries."""

    time_limit_s: float = 60.0  # the seed's "within one minute"
    seed: int = 0
    box_jitter_m: float = 0.02  # box placed uniformly within +-jitter of A in x and y
    arm: ArmSide = "right"
    countdown_s: float = 0.0  # 0: running starts at start(); the console uses a few seconds
    # Outcomes must persist this long before they count: a released box settles, a falling box passes
    # through "neither lifted nor resting" for a few frames, and neither should end a trial early.
    confirm_s: float = 0.3
    retargeter: str = ""
    operator: str = ""
    trial_index: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise TrialError(f"time_limit_s must be a positive number of seconds, got {self.time_limit_s!r} (seed: 60)")
        if not (math.isfinite(self.box_jitter_m) and 0.0 <= self.box_jitter_m <= 0.1):
            raise TrialError(f"box_jitter_m must be within 0..0.1 m, got {self.box_jitter_m!r}")
        if not (math.isfinite(self.countdown_s) and 0.0 <= self.countdown_s <= 30.0):
            raise TrialError(f"countdown_s must be within 0..30 s, got {self.countdown_s!r}")
        if not (math.isfinite(self.confirm_s) and 0.0 <= self.confirm_s <= 5.0):
            raise TrialError(f"confirm_s must be within 0..5 s, got {self.confirm_s!r}")
        if self.arm not in ARM_SIDES:
            raise TrialError(f"arm must be one of {list(ARM_SIDES)}, got {self.arm!r}")


@dataclass(frozen=True)
class TrialMetrics:
    """What happened during the running phase, for explaining an outcome (not for deciding it)."""

    path_length_m: float = 0.0  # distance the gripper tip travelled
    grasp_attempts: int = 0  # gripper close commands (open -> closed transitions)
    grasps: int = 0  # times the box actually became held
    min_box_distance_m: float = math.inf  # closest the gripper tip came to the box centre
    box_to_zone_m: float = math.inf  # box centre to zone B's centre (horizontal), at the end
    time_to_first_grasp_s: float | None = None
    joint_limit_clamps: int = 0  # gate passes that pulled a joint back inside its limits (trial arm)
    velocity_clamps: int = 0  # gate passes that shortened a joint step to the velocity limit
    active_fraction: float = 0.0  # share of observed ticks the gate followed the operator
    # Mean tilt of the gripper from pointing straight down while its tip was within APPROACH_RADIUS_M of the
    # box and not holding it (None: it never came that close). The box is narrow and tall: a tilted gripper
    # meets it with a finger, so this explains knock-overs.
    approach_tilt_deg: float | None = None


@dataclass(frozen=True)
class TrialEvent:
    """Something the referee saw, for the console log and the recording's events channel."""

    t_s: float  # simulated time
    name: str  # "reset", "countdown", "running", "close", "open", "grasp", "release", "lifted", "outcome"
    detail: str = ""


@dataclass(frozen=True)
class TrialResult:
    """The verdict on one finished trial."""

    outcome: TrialOutcome
    reason: str
    time_s: float  # from running to the outcome (for a success: when the box came to rest in B, released)
    metrics: TrialMetrics
    retargeter: str
    operator: str
    trial_index: int
    seed: int
    box_start_xy_m: tuple[float, float]

    @property
    def success(self) -> bool:
        return self.outcome == "success"

    def to_row(self) -> dict[str, float | int | str | bool | None]:
        """A flat, self-describing row (units in the key names) for JSON and tables."""
        m = self.metrics
        return {
            "retargeter": self.retargeter,
            "operator": self.operator,
            "trial_index": self.trial_index,
            "seed": self.seed,
            "outcome": self.outcome,
            "success": self.success,
            "reason": self.reason,
            "time_s": round(self.time_s, 4),
            "path_length_m": round(m.path_length_m, 4),
            "grasp_attempts": m.grasp_attempts,
            "grasps": m.grasps,
            "min_box_distance_m": _finite_or_none(m.min_box_distance_m),
            "box_to_zone_m": _finite_or_none(m.box_to_zone_m),
            "time_to_first_grasp_s": None if m.time_to_first_grasp_s is None else round(m.time_to_first_grasp_s, 4),
            "joint_limit_clamps": m.joint_limit_clamps,
            "velocity_clamps": m.velocity_clamps,
            "active_fraction": round(m.active_fraction, 4),
            "approach_tilt_deg": None if m.approach_tilt_deg is None else round(m.approach_tilt_deg, 2),
            "box_start_x_m": round(self.box_start_xy_m[0], 4),
            "box_start_y_m": round(self.box_start_xy_m[1], 4),
        }


def _finite_or_none(value: float) -> float | None:
    return round(value, 4) if math.isfinite(value) else None


@dataclass(frozen=True)
class TrialStatus:
    """A snapshot for displays: where the trial stands now."""

    phase: TrialPhase
    elapsed_s: float  # running time so far (0 before running, frozen at the outcome)
    time_left_s: float
    countdown_left_s: float
    box_held: bool
    box_lifted: bool
    box_in_zone: bool
    metrics: TrialMetrics
    outcome: TrialOutcome | None = None
    reason: str = ""


class PickPlaceTrial:
    """Referee of one trial at a time on one world; see the module docstring for phases and threading."""

    def __init__(self, world: SimWorld, config: TrialConfig | None = None):
        scene = world.scene
        if scene.target_object is None or scene.target_zone is None or scene.table_top_z_m is None:
            raise TrialError(f"scene {scene.name!r} has no box and zone B; build the world with 'pick_and_place'")
        self.world = world
        self.config = config or TrialConfig()
        self._lock = threading.Lock()
        self._box_a_xy = tuple(scene.object(scene.target_object).position_m[:2])
        self._reset_bookkeeping()
        self._box_start_xy: tuple[float, float] = (float(self._box_a_xy[0]), float(self._box_a_xy[1]))
        self._phase: TrialPhase = "ready"
        self._status = self._snapshot(None)
        self._events: list[TrialEvent] = []

    # -- lifecycle (world-owner thread) ------------------------------------------------------------------
    def reset(self, config: TrialConfig | None = None) -> np.ndarray:
        """World to neutral, box at A moved by the seeded jitter; returns the box's start position (3,) m.

        The caller owning a control loop must also make its gate forget the pre-reset targets (a fresh
        loop, or ``ControlLoop.request_scene_reset`` before this), or the arm is pulled back on the next hold.
        """
        with self._lock:
            if config is not None:
                self.config = config
            cfg = self.config
            self.world.reset()
            rng = np.random.default_rng([cfg.seed, 0x7121A1])  # the box placement depends on the seed only
            offset = rng.uniform(-cfg.box_jitter_m, cfg.box_jitter_m, 2)
            box = self.world.scene.target_object
            assert box is not None
            position = np.array(self.world.object_pose(box)[0])
            position[:2] = np.asarray(self._box_a_xy) + offset
            self.world.move_object(box, position)
            self._box_start_xy = (float(position[0]), float(position[1]))
            self._reset_bookkeeping()
            self._phase = "ready"
            where = f"box at ({position[0]:.3f}, {position[1]:.3f}) m"
            self._events = [TrialEvent(self.world.sim_time_s, "reset", where)]
            self._status = self._snapshot(None)
            return position

    def start(self, t_s: float | None = None) -> None:
        """Give the start signal at ``t_s`` (simulated time; default now): countdown, then running."""
        with self._lock:
            if self._phase != "ready":
                raise TrialError(f"start() needs a trial in phase 'ready', it is {self._phase!r}; call reset() first")
            now = self.world.sim_time_s if t_s is None else float(t_s)
            self._last_t = now
            self._t_go = now + self.config.countdown_s
            if self.config.countdown_s > 0:
                self._phase = "countdown"
                self._events.append(TrialEvent(now, "countdown", f"{self.config.countdown_s:g} s"))
            else:
                self._begin_running(now)
            self._status = self._snapshot(None)

    def give_up(self, reason: str = "the operator gave up") -> None:
        """End a running (or counting-down) trial as ``gave_up``; thread-safe, takes effect at once."""
        with self._lock:
            if self._phase in ("countdown", "running"):
                self._finish(self._last_t, "gave_up", reason)
                self._status = self._snapshot(None)

    def observe(
        self,
        loop_status: LoopStatus | None = None,
        decisions: Mapping[ArmSide, GateDecision] | None = None,
        robot_state: RobotState | None = None,
    ) -> TrialStatus:
        """Take in one control tick (after physics); returns the status. Robot state defaults to the world's."""
        with self._lock:
            if self._phase in ("ready", "done"):
                return self._status
            state = robot_state if robot_state is not None else self.world.state()
            now = state.sim_time_s
            self._last_t = now
            if self._phase == "countdown":
                if now + 1e-9 < self._t_go:
                    self._status = self._snapshot(None)
                    return self._status
                self._begin_running(self._t_go)
            score = self._scorer.update() if self._scorer is not None else None
            assert score is not None
            self._measure(now, state, decisions, score)
            self._judge(now, loop_status, score)
            self._status = self._snapshot(score)
            return self._status

    def observe_loop(self, loop: LoopView) -> TrialStatus:
        """``observe`` fed from a control loop; call it from the loop's ``on_tick`` hook (its thread)."""
        return self.observe(loop.status(), loop.last_decisions(), loop.robot_state())

    # -- thread-safe reads --------------------------------------------------------------------------------
    def status(self) -> TrialStatus:
        with self._lock:
            return self._status

    def result(self) -> TrialResult | None:
        with self._lock:
            return self._result

    def events(self) -> tuple[TrialEvent, ...]:
        with self._lock:
            return tuple(self._events)

    @property
    def box_start_xy_m(self) -> tuple[float, float]:
        return self._box_start_xy

    # -- internals (lock held) ----------------------------------------------------------------------------
    def _reset_bookkeeping(self) -> None:
        self._scorer: PickPlaceScorer | None = None
        self._result: TrialResult | None = None
        self._t_go = 0.0
        self._t_run = 0.0
        self._last_t = self.world.sim_time_s
        self._metrics = TrialMetrics()
        self._last_tip: np.ndarray | None = None
        self._last_closed: bool | None = None
        self._last_held = False
        self._ever_lifted = False
        self._counters0: GateCounters | None = None
        self._ticks = 0
        self._active_ticks = 0
        self._approach_tilt_sum_deg, self._approach_ticks = 0.0, 0
        self._pending: tuple[TrialOutcome, float, str] | None = None  # an outcome waiting for confirmation
        self._success_since: float | None = None

    def _begin_running(self, t_s: float) -> None:
        self._phase = "running"
        self._t_run = t_s
        self._scorer = PickPlaceScorer(self.world, start_time_s=t_s)
        self._events.append(TrialEvent(t_s, "running", f"limit {self.config.time_limit_s:g} s"))

    def _measure(
        self, now: float, state: RobotState, decisions: Mapping[ArmSide, GateDecision] | None, score: PickPlaceStatus
    ) -> None:
        arm = state.arms[self.config.arm]
        tip = (self.world.T_world_base @ np.append(np.asarray(arm.T_base_ee)[:3, 3], 1.0))[:3]  # (3,) world
        box = self.world.scene.target_object
        assert box is not None and self.world.scene.target_zone is not None
        box_pos = self.world.object_pose(box)[0]
        if not score.held and float(np.linalg.norm(tip - box_pos)) < APPROACH_RADIUS_M:
            pointing = self.world.T_world_base[:3, :3] @ np.asarray(arm.T_base_ee)[:3, 2]  # the tool's z axis
            self._approach_tilt_sum_deg += math.degrees(math.acos(float(np.clip(-pointing[2], -1.0, 1.0))))
            self._approach_ticks += 1
        m = self._metrics
        path = m.path_length_m + (float(np.linalg.norm(tip - self._last_tip)) if self._last_tip is not None else 0.0)
        self._last_tip = tip
        attempts, grasps, first = m.grasp_attempts, m.grasps, m.time_to_first_grasp_s
        clamps, vclamps = m.joint_limit_clamps, m.velocity_clamps
        decision = None if decisions is None else decisions.get(self.config.arm)
        closed = bool(decision.command.gripper_closed) if decision is not None else bool(arm.gripper_closed_cmd)
        if closed and self._last_closed is False:
            attempts += 1
            self._events.append(TrialEvent(now, "close", f"attempt {attempts}"))
        elif not closed and self._last_closed:
            self._events.append(TrialEvent(now, "open"))
        self._last_closed = closed
        if score.held and not self._last_held:
            grasps += 1
            first = now - self._t_run if first is None else first
            self._events.append(TrialEvent(now, "grasp", f"grasp {grasps}"))
        elif self._last_held and not score.held:
            self._events.append(TrialEvent(now, "release"))
        self._last_held = score.held
        if score.lifted and not self._ever_lifted:
            self._ever_lifted = True
            self._events.append(TrialEvent(now, "lifted"))
        if decision is not None:
            self._ticks += 1
            self._active_ticks += decision.status == "active"
            if self._counters0 is None:
                self._counters0 = decision.counters
            clamps = decision.counters.position_clamps - self._counters0.position_clamps
            vclamps = decision.counters.velocity_clamps - self._counters0.velocity_clamps
        zone = self.world.scene.target_zone
        self._metrics = replace(
            m,
            path_length_m=path,
            grasp_attempts=attempts,
            grasps=grasps,
            min_box_distance_m=min(m.min_box_distance_m, float(np.linalg.norm(tip - box_pos))),
            box_to_zone_m=float(np.hypot(box_pos[0] - zone.center_xy_m[0], box_pos[1] - zone.center_xy_m[1])),
            time_to_first_grasp_s=first,
            joint_limit_clamps=clamps,
            velocity_clamps=vclamps,
            active_fraction=self._active_ticks / self._ticks if self._ticks else 0.0,
            approach_tilt_deg=self._approach_tilt_sum_deg / self._approach_ticks if self._approach_ticks else None,
        )

    def _judge(self, now: float, loop_status: LoopStatus | None, score: PickPlaceStatus) -> None:
        elapsed = now - self._t_run
        if loop_status is not None and loop_status.estop:
            arm = loop_status.arms.get(self.config.arm)
            self._finish(now, "estopped", arm.reason if arm is not None else "the e-stop latched")
            return
        candidate: tuple[TrialOutcome, str] | None = None
        if score.success:
            candidate = ("success", "the box rests upright inside zone B, released")
        elif score.knocked_over and not score.held:
            candidate = ("knocked_over", "the box tipped over (more than 45 degrees from upright)")
        elif score.dropped:
            candidate = ("dropped", "the box was lifted, then let go or lost outside zone B")
        if candidate is None:
            self._pending = None
        elif self._pending is None or self._pending[0] != candidate[0]:
            self._pending = (candidate[0], now, candidate[1])
        if self._pending is not None and now - self._pending[1] >= self.config.confirm_s - 1e-9:
            outcome, since, reason = self._pending
            self._finish(now, outcome, reason, time_s=since - self._t_run)
        elif elapsed >= self.config.time_limit_s - 1e-9:
            self._finish(now, "timeout", self._timeout_reason(score))

    def _timeout_reason(self, score: PickPlaceStatus) -> str:
        limit = f"{self.config.time_limit_s:g} s"
        if score.held:
            return f"the box was still held after {limit}"
        if self._metrics.grasps:
            return f"the box was grasped but not placed in zone B within {limit}"
        if self._metrics.grasp_attempts:
            return f"{self._metrics.grasp_attempts} grasp attempt(s), none held the box, within {limit}"
        return f"the gripper never closed on the box within {limit}"

    def _finish(self, now: float, outcome: TrialOutcome, reason: str, time_s: float | None = None) -> None:
        if self._phase == "done":
            return
        self._phase = "done"
        duration = (now - self._t_run) if time_s is None else time_s
        duration = max(0.0, min(duration, self.config.time_limit_s)) if outcome == "timeout" else max(0.0, duration)
        cfg = self.config
        self._result = TrialResult(
            outcome=outcome,
            reason=reason,
            time_s=duration,
            metrics=self._metrics,
            retargeter=cfg.retargeter,
            operator=cfg.operator,
            trial_index=cfg.trial_index,
            seed=cfg.seed,
            box_start_xy_m=self._box_start_xy,
        )
        self._events.append(TrialEvent(now, "outcome", f"{outcome}: {reason} ({duration:.2f} s)"))

    def _snapshot(self, score: PickPlaceStatus | None) -> TrialStatus:
        cfg = self.config
        now = self._last_t
        if self._phase == "done" and self._result is not None:
            elapsed = self._result.time_s
        elif self._phase == "running":
            elapsed = max(0.0, now - self._t_run)
        else:
            elapsed = 0.0
        countdown_left = max(0.0, self._t_go - now) if self._phase == "countdown" else 0.0
        result = self._result
        return TrialStatus(
            phase=self._phase,
            elapsed_s=elapsed,
            time_left_s=max(0.0, cfg.time_limit_s - elapsed),
            countdown_left_s=countdown_left,
            box_held=bool(score.held) if score is not None else False,
            box_lifted=bool(score.lifted) if score is not None else False,
            box_in_zone=bool(score.in_zone) if score is not None else False,
            metrics=self._metrics,
            outcome=None if result is None else result.outcome,
            reason="" if result is None else result.reason,
        )
