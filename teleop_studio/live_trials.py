"""Live pick-and-place trials in a running studio: start, countdown, referee, outcome and the session's scoreboard.

A person (headset or gizmos) or a watched simulated operator does the trial; :class:`LiveTrials` only
resets the scene, gives the start signal and keeps the score, with the same referee as the headless runner
(:class:`~teleop_studio.trials.trial.PickPlaceTrial`).

Threading: the world belongs to the control loop's thread, so requests (``start``, ``watch``) are queued
and carried out by :meth:`LiveTrials.on_tick`, which the loop calls after every tick. A start takes two
ticks: the first queues the loop's own scene reset (so the safety gate forgets pre-reset targets and the
retargeter re-anchors), the second, once that reset has run, places the box and starts the referee.
Through the countdown the safety gate holds both arms (``hold_paused``): the trial starts from neutral
whatever the operator does before the start signal, and a clutch anchors at the signal.
Everything else (``status``, ``scoreboard``, ``give_up``) is safe from any thread, e.g. viser callbacks.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from teleop_studio.control.loop import ControlLoop
from teleop_studio.control.status import LoopStatus
from teleop_studio.data import Recorder
from teleop_studio.errors import TeleopError
from teleop_studio.operators.source import OperatorSource
from teleop_studio.robot.description import ARM_SIDES, ArmSide
from teleop_studio.sim.world import SimWorld
from teleop_studio.trials.simulated_operator import OperatorProfile, make_operators
from teleop_studio.trials.trial import PickPlaceTrial, TrialConfig, TrialError, TrialResult, TrialStatus
from teleop_studio.watch_operator import WatchedOperator

logger = logging.getLogger(__name__)

LivePhase = Literal["idle", "starting", "countdown", "running", "done"]


class LiveTrialError(TeleopError, ValueError):
    """A live trial cannot start now (one is under way, the e-stop is latched) or was asked for wrongly."""


@dataclass(frozen=True)
class LiveTrialsConfig:
    countdown_s: float = 3.0  # the start signal: "3, 2, 1, go", so the operator is ready when the clock runs
    operators: int = 2  # simulated operators offered in watch mode (0 careful, 1 brisk, as in the runner)
    operator_seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.countdown_s) and 0.0 <= self.countdown_s <= 30.0):
            raise LiveTrialError(f"countdown_s must be within 0..30 s, got {self.countdown_s!r} (the console uses 3)")
        if not 1 <= self.operators <= 10:
            raise LiveTrialError(f"operators must be within 1..10, got {self.operators!r}")


@dataclass(frozen=True)
class ScoreRow:
    """One finished trial of this session."""

    number: int  # 1, 2, ... in the order the trials were started
    result: TrialResult
    source: str  # the operator source that drove it ("webxr", "gizmo", "watch:operator_0_careful", ...)
    watched: bool  # a simulated operator did it


@dataclass(frozen=True)
class LiveTrialStatus:
    """What the console shows: the session-level phase plus the referee's own snapshot."""

    phase: LivePhase
    number: int  # the current (or last) trial's number; 0 before the first
    trial: TrialStatus | None  # None before the first trial has been reset
    config: TrialConfig | None
    watching: str | None  # the simulated operator's name in watch mode
    box_start_xy_m: tuple[float, float] | None
    result: TrialResult | None


@dataclass
class _Request:
    """A start waiting for the loop thread; ``stage`` moves queued -> resetting, then the trial starts."""

    config: TrialConfig
    watch: WatchedOperator | None
    stage: Literal["queued", "resetting"] = "queued"
    cancelled: bool = False  # set under the lock by give_up()
    previous_source: OperatorSource | None = None  # set when watch mode switched the loop's source


@dataclass
class _Active:
    number: int
    config: TrialConfig
    watch: WatchedOperator | None
    previous_source: OperatorSource | None
    source_name: str
    events_forwarded: int = 0
    last: TrialStatus | None = None
    paused: bool = False  # the gate holds the arms through the countdown


class LiveTrials:
    """The live trials of one studio session; see the module docstring for the threading rules."""

    def __init__(
        self,
        world: SimWorld,
        loop: ControlLoop,
        recorder: Recorder | None = None,
        config: LiveTrialsConfig | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.config = config or LiveTrialsConfig()
        self.world, self.loop, self.recorder, self.clock = world, loop, recorder, clock
        self.trial = PickPlaceTrial(world)  # raises TrialError for a scene without box and zone B
        self.operators: dict[str, OperatorProfile] = {
            p.name: p for p in make_operators(self.config.operators, self.config.operator_seed)
        }
        self._lock = threading.Lock()
        self._request: _Request | None = None
        self._active: _Active | None = None
        self._started = 0
        self._rows: list[ScoreRow] = []
        self._status = LiveTrialStatus("idle", 0, None, None, None, None, None)

    # -- requests (any thread) ----------------------------------------------------------------------------
    def start(self, *, arm: ArmSide = "right", time_limit_s: float = 60.0, operator: str = "") -> int:
        """Queue a trial for a person; returns its number. ``operator`` labels the scoreboard row."""
        return self._queue(arm, time_limit_s, operator or "human", None)

    def watch(self, operator: str, *, arm: ArmSide = "right", time_limit_s: float = 60.0) -> int:
        """Queue a trial done by the simulated operator ``operator`` (a name in :attr:`operators`)."""
        profile = self.operators.get(operator)
        if profile is None:
            raise LiveTrialError(f"unknown simulated operator {operator!r}; choose one of {sorted(self.operators)}")
        with self._lock:
            self._check_idle()
        status = self.loop.status()
        retargeter = status.retargeter if status is not None else self.loop.retargeter.name
        watch = WatchedOperator(  # ~0.5 s of noise tracks: built here, never on the loop thread
            profile,
            self.world,
            retargeter=retargeter,
            arm=arm,
            seed=self._started + 1,
            time_limit_s=time_limit_s,
            rate_hz=self.loop.config.rate_hz,
            clock=self.clock,
        )
        return self._queue(arm, time_limit_s, profile.name, watch)

    def give_up(self, reason: str = "the operator gave up (console)") -> None:
        """End the trial under way as ``gave_up`` (or cancel one not started yet)."""
        with self._lock:
            if self._request is not None:
                self._request.cancelled = True
                return
        self.trial.give_up(reason)

    def end_for_scene_reset(self) -> bool:
        """The scene is about to be reset (the console's button): a trial under way ends as ``gave_up`` with
        that reason, since the referee would otherwise judge a box teleported back to A. Returns whether one did."""
        with self._lock:
            busy = self._request is not None or self._active is not None
        if busy:
            self.give_up("the scene was reset during the trial")
        return busy

    def _queue(self, arm: ArmSide, time_limit_s: float, operator: str, watch: WatchedOperator | None) -> int:
        if arm not in ARM_SIDES:
            raise LiveTrialError(f"arm must be one of {list(ARM_SIDES)}, got {arm!r}")
        loop_status = self.loop.status()
        if loop_status is not None and loop_status.estop:
            raise LiveTrialError("the e-stop is latched: reset it first (a trial would end as 'estopped' at once)")
        retargeter = loop_status.retargeter if loop_status is not None else self.loop.retargeter.name
        with self._lock:
            self._check_idle()
            number = self._started + 1
            try:
                config = TrialConfig(
                    time_limit_s=float(time_limit_s),
                    seed=number,  # the box placement varies per trial and is reproducible per session
                    arm=arm,
                    countdown_s=self.config.countdown_s,
                    retargeter=retargeter,
                    operator=operator,
                    trial_index=number,
                )
            except TrialError as exc:
                raise LiveTrialError(f"cannot start the trial: {exc}") from exc
            self._started = number
            self._request = _Request(config, watch)
            self._status = LiveTrialStatus("starting", number, self._status.trial, config, _name(watch), None, None)
        return number

    def _check_idle(self) -> None:
        """Lock held."""
        if self._request is not None or self._active is not None:
            raise LiveTrialError("a trial is already under way: finish it or press 'Give up' first")

    # -- thread-safe reads --------------------------------------------------------------------------------
    def status(self) -> LiveTrialStatus:
        with self._lock:
            return self._status

    def scoreboard(self) -> tuple[ScoreRow, ...]:
        with self._lock:
            return tuple(self._rows)

    # -- the loop thread ----------------------------------------------------------------------------------
    def on_tick(self, loop_status: LoopStatus) -> None:
        """Call from the loop's ``on_tick`` hook, every tick. Idle, it costs a lock and two reads."""
        with self._lock:
            request = self._request
        if request is not None:
            self._advance(request)
            return
        active = self._active
        if active is None:
            return
        trial_status = self.trial.observe_loop(self.loop)
        if active.paused and trial_status.phase != "countdown":  # the start signal (or the end): arms free
            self.loop.request_resume()
            active.paused = False
        if active.watch is not None:
            gave_up = active.watch.step(trial_status, self.loop.robot_state())
            if gave_up is not None and trial_status.phase != "done":
                self.trial.give_up(f"the simulated operator gave up: {gave_up}")
                trial_status = self.trial.status()
        self._forward_events(active)
        if trial_status is not active.last:
            active.last = trial_status
            self._publish(active, trial_status)
        if trial_status.phase == "done":
            self._finish(active)

    def _advance(self, request: _Request) -> None:
        if request.stage == "queued":
            with self._lock:
                cancelled = request.cancelled
            if not cancelled:
                self.loop.request_scene_reset()  # runs at the start of the next tick, before the next on_tick
                if request.watch is not None:
                    request.previous_source = self.loop.source
                    self.loop.request_source(request.watch)
            request.stage = "resetting"
            return
        with self._lock:
            if request.cancelled:
                self._request = None
                self._status = LiveTrialStatus("idle", self._started, self._status.trial, None, None, None, None)
        if request.cancelled:
            if request.previous_source is not None:
                self.loop.request_source(request.previous_source)
            logger.info("trial %d cancelled before it started", request.config.trial_index)
            return
        cfg = request.config
        box = self.trial.reset(cfg)
        self.trial.start()
        source_name = request.watch.name if request.watch is not None else self.loop.source.name
        active = _Active(cfg.trial_index, cfg, request.watch, request.previous_source, source_name)
        if cfg.countdown_s > 0:  # the seed's trial starts from neutral: nothing moves before the start signal
            self.loop.request_pause("countdown: the arm waits at its start pose for the start signal")
            active.paused = True
        with self._lock:
            self._request, self._active = None, active
            cancelled = request.cancelled  # give_up() between the check above and here
        if cancelled:
            self.trial.give_up("the operator gave up before the start")
        logger.info(
            "trial %d started: arm %s, limit %g s, retargeter %s, operator %s, box at (%.3f, %.3f) m",
            cfg.trial_index, cfg.arm, cfg.time_limit_s, cfg.retargeter, cfg.operator, box[0], box[1],
        )  # fmt: skip
        self._forward_events(active)
        self._publish(active, self.trial.status())

    def _publish(self, active: _Active, trial_status: TrialStatus) -> None:
        phase: LivePhase = "idle" if trial_status.phase == "ready" else trial_status.phase
        status = LiveTrialStatus(
            phase,
            active.number,
            trial_status,
            active.config,
            _name(active.watch),
            self.trial.box_start_xy_m,
            self.trial.result() if trial_status.phase == "done" else None,
        )
        with self._lock:
            self._status = status

    def _forward_events(self, active: _Active) -> None:
        """The referee's events into the session recording, when one is on (``trial.grasp``, ...)."""
        events = self.trial.events()
        new = events[active.events_forwarded :]
        active.events_forwarded = len(events)
        if not new or self.recorder is None or not self.recorder.recording:
            return
        now = self.clock()
        for event in new:
            self.recorder.offer_event(
                f"trial.{event.name}", now, detail=event.detail, sim_time_s=f"{event.t_s:.4f}", trial=active.number
            )

    def _finish(self, active: _Active) -> None:
        result = self.trial.result()
        assert result is not None  # phase "done" always has a verdict
        row = ScoreRow(active.number, result, active.source_name, active.watch is not None)
        if active.watch is not None:
            active.watch.stop()
            if active.previous_source is not None:
                self.loop.request_source(active.previous_source)
        with self._lock:
            self._active = None
            self._rows.append(row)
        logger.info(
            "trial %d: %s in %.2f s (%s); retargeter %s, operator %s via %s",
            row.number, result.outcome, result.time_s, result.reason, result.retargeter, result.operator, row.source,
        )  # fmt: skip
        if self.recorder is not None and self.recorder.recording:
            self.recorder.offer_event(
                "trial.result", self.clock(), trial=row.number, source=row.source, **result.to_row()
            )


def _name(watch: WatchedOperator | None) -> str | None:
    return None if watch is None else watch.profile.name
