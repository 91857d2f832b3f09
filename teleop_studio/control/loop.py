"""The fixed-rate control loop: source -> gate (admit) -> retargeter -> gate (decide) -> robot -> physics.

It owns the world, the gate and the retargeter; nothing else touches them. Other threads talk to it only
through ``request_*`` methods (queued, applied at the start of the next pass) and read it only through
``status()`` / ``robot_state()`` (frozen snapshots under a lock), so the loop never waits on a browser.

Two ways to drive it:

- ``tick()`` by hand, with an injected ``clock`` (tests, faster than real time): each tick runs one
  control pass and steps physics by however much the clock advanced (2 steps per 1/120 s at 240 Hz).
- ``run()`` / ``start()`` in real time: ticks at ``rate_hz``; between ticks it sleeps on the source's
  "new frame" signal, and a frame arriving mid-period is turned into a command at once (a control pass
  without physics). The velocity clamp uses the real time since the last command, so extra passes never
  make the arm faster. This keeps input-to-command latency at the compute cost, not at up to one period.
"""

from __future__ import annotations

import math
import queue
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from teleop_studio.control.safety_gate import GateConfig, GateDecision, InputVerdict, SafetyGate
from teleop_studio.control.status import ArmLoopStatus, LoopStatus
from teleop_studio.control.timing import LatencyStats, RateCounter, StageTimer, latency_stats
from teleop_studio.errors import TeleopError
from teleop_studio.models.retargeter import Retargeter
from teleop_studio.operators.source import OperatorSource
from teleop_studio.robot.description import ARM_SIDES, ArmSide
from teleop_studio.types import ArmCommand, OperatorFrame, RobotState


class LoopConfigError(TeleopError, ValueError):
    """A control-loop setting cannot work (a rate that does not divide the physics rate, ...)."""


class SteppedRobot(Protocol):
    """What the loop needs of a world: the Robot interface plus a fixed-step clock (SimWorld has it)."""

    time_step_s: float

    def command(self, cmd: ArmCommand) -> None: ...
    def state(self) -> RobotState: ...
    def step(self, n_steps: int = 1) -> None: ...
    def reset(self) -> None: ...


@dataclass(frozen=True)
class LoopConfig:
    rate_hz: float = 120.0
    sides: tuple[ArmSide, ...] = ARM_SIDES
    max_steps_per_tick: int = 8  # beyond this the sim drops time instead of spiralling further behind
    wake_on_input: bool = True
    deadman_threshold: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and 1.0 <= self.rate_hz <= 1000.0):
            raise LoopConfigError(f"rate_hz must be within 1..1000 Hz, got {self.rate_hz!r} (the console uses 120)")
        if not set(self.sides) <= set(ARM_SIDES) or not self.sides:
            raise LoopConfigError(f"sides must be a non-empty subset of {list(ARM_SIDES)}, got {self.sides!r}")


TickHook = Callable[[LoopStatus], None]
_STATS_EVERY_TICKS = 30
_MAX_CONSECUTIVE_FAILURES = 10
_RECENT_LATENCIES = 2000


class ControlLoop:
    """One owner for world, gate and retargeter; see the module docstring for the threading rules."""

    def __init__(
        self,
        robot: SteppedRobot,
        source: OperatorSource,
        retargeter: Retargeter,
        config: LoopConfig | None = None,
        *,
        gate: SafetyGate | None = None,
        clock: Callable[[], float] = time.monotonic,
        on_tick: TickHook | None = None,
        on_frame: Callable[[OperatorFrame], None] | None = None,
    ):
        self.config = config or LoopConfig()
        self.period_s = 1.0 / self.config.rate_hz
        ratio = self.period_s / robot.time_step_s
        if ratio < 1.0 - 1e-9:
            raise LoopConfigError(
                f"loop rate {self.config.rate_hz} Hz is faster than the physics rate {1 / robot.time_step_s:.0f} Hz; "
                "lower rate_hz"
            )
        self.robot, self.source, self.retargeter = robot, source, retargeter
        self.gate = gate or SafetyGate(GateConfig(control_period_s=self.period_s))
        self.clock = clock
        self.on_tick = on_tick
        self.on_frame = on_frame  # called on the loop thread with every new operator frame it reads (recording)
        self.timer = StageTimer(time.perf_counter)
        self._requests: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._state = robot.state()
        self._status: LoopStatus | None = None
        self._decisions: dict[ArmSide, GateDecision] = {}
        self._last_frame: OperatorFrame | None = None
        self._input_rate = RateCounter()
        self._loop_rate = RateCounter()
        self._latencies: list[float] = []  # seconds from frame.t_s to command, one per new frame
        self._recent_latencies: deque[float] = deque(maxlen=_RECENT_LATENCIES)  # for the status line
        self._error: str | None = None
        self._consecutive_failures = 0
        self._t_origin: float | None = None
        self._steps_done = 0
        self._dropped_steps = 0
        self._ticks = 0
        self._stage_ms: dict[str, LatencyStats] = {}
        self._input_to_command_ms: LatencyStats | None = None

    # -- thread-safe requests and reads -------------------------------------------------------------------
    def request_estop(self, reason: str = "e-stop pressed in the console") -> None:
        self._requests.put(lambda: self.gate.estop(reason))

    def request_reset_estop(self) -> None:
        self._requests.put(self.gate.reset_estop)

    def request_source(self, source: OperatorSource) -> None:
        self._requests.put(lambda: self._switch_source(source))

    def request_retargeter(self, retargeter: Retargeter) -> None:
        self._requests.put(lambda: self._switch_retargeter(retargeter))

    def request_scene_reset(self) -> None:
        self._requests.put(self._reset_scene)

    def request_pause(self, reason: str) -> None:
        """Hold both arms whatever the operator does (see ``SafetyGate.pause``) from the next tick on."""
        self._requests.put(lambda: self.gate.pause(reason))

    def request_resume(self) -> None:
        """End a pause; the retargeter starts afresh, so a clutch held through the pause anchors now instead
        of jumping to the hand motion made while paused."""
        self._requests.put(self._resume)

    def status(self) -> LoopStatus | None:
        with self._lock:
            return self._status

    def robot_state(self) -> RobotState:
        with self._lock:
            return self._state

    def last_decisions(self) -> dict[ArmSide, GateDecision]:
        """This tick's gate decisions (verdict + the command sent); for ``on_tick`` hooks on the loop thread."""
        return dict(self._decisions)

    def last_frame(self) -> OperatorFrame | None:
        """The newest operator frame the loop has read (for display; a reference swap, safe to read)."""
        return self._last_frame

    def latencies_s(self) -> np.ndarray:
        """(N,) input-to-command latencies measured so far (seconds, loop clock)."""
        with self._lock:
            return np.array(self._latencies)

    # -- stepping -----------------------------------------------------------------------------------------
    def tick(self) -> LoopStatus:
        """One control pass and the physics steps that bring sim time up to the clock."""
        tick_start = time.perf_counter()
        now = self.clock()
        self._loop_rate.mark(now)
        self._apply_requests()
        self._control_pass(now)
        with self.timer.section("physics"):
            self._step_physics(now)
        with self.timer.section("state"):
            state = self.robot.state()
        self._ticks += 1
        self.timer.record("tick", time.perf_counter() - tick_start)
        status = self._make_status(now, state)
        with self._lock:
            self._state, self._status = state, status
        if self.on_tick is not None:
            self.on_tick(status)
        return status

    def run(self, duration_s: float | None = None) -> None:
        """Tick in real time on this thread until ``stop()`` or ``duration_s`` of loop clock."""
        start = self.clock()
        next_tick = start
        while not self._stop.is_set() and (duration_s is None or self.clock() - start < duration_s):
            now = self.clock()
            try:
                if now >= next_tick:
                    self.tick()
                    self._consecutive_failures = 0
                    next_tick += self.period_s
                    if self.clock() > next_tick + self.period_s:  # overran a whole period: re-phase, don't burst
                        next_tick = self.clock() + self.period_s
                elif self.config.wake_on_input and self.source.wait_new(next_tick - now):
                    self._apply_requests()
                    self._control_pass(self.clock())
                elif not self.config.wake_on_input:
                    self._stop.wait(next_tick - now)
            except Exception as exc:  # noqa: BLE001 - a dying loop thread would leave the robot unwatched
                self._on_failure(exc)
                next_tick = self.clock() + self.period_s

    def _on_failure(self, exc: Exception) -> None:
        """Latch the e-stop and say why; after repeated failures stop, visibly, rather than spin."""
        self._consecutive_failures += 1
        message = f"control loop failed: {type(exc).__name__}: {exc}"
        self.gate.estop(message)
        with self._lock:
            self._error = message
        if self._consecutive_failures == 1:
            traceback.print_exc(file=sys.stderr)
        if self._consecutive_failures >= _MAX_CONSECUTIVE_FAILURES:
            with self._lock:
                self._error = f"control loop STOPPED after {self._consecutive_failures} failures; last: {message}"
            self._stop.set()

    def health(self) -> tuple[bool, str | None]:
        """(the loop thread is running, the last failure message or None); thread-safe."""
        with self._lock:
            error = self._error
        return self._thread is not None and self._thread.is_alive() and not self._stop.is_set(), error

    def start(self) -> None:
        """Run in a daemon thread (the console's mode)."""
        if self._thread is not None and self._thread.is_alive():
            raise LoopConfigError("the control loop is already running; call stop() before start()")
        self._stop.clear()
        self._thread = threading.Thread(target=self.run, name="teleop-control-loop", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            if not self._thread.is_alive():  # keep the handle of a thread that would not stop: it still runs
                self._thread = None

    def thread_alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # -- the pipeline -------------------------------------------------------------------------------------
    def _control_pass(self, now: float) -> None:
        with self.timer.section("read"):
            frame = self.source.latest()
        is_new = frame is not None and frame is not self._last_frame
        if is_new:
            assert frame is not None
            self._input_rate.mark(frame.t_s)
            self._last_frame = frame
            if self.on_frame is not None:
                self.on_frame(frame)
        with self.timer.section("admit"):
            needs = {side: self.retargeter.inputs_needed(side) for side in self.config.sides}
            verdicts = self.gate.admit(frame, now, needs)
        for side in self.config.sides:
            self._decisions[side] = self._drive_arm(side, frame, verdicts[side], now)
        if is_new and frame is not None:
            latency_s = self.clock() - frame.t_s
            with self._lock:
                self._latencies.append(latency_s)
                self._recent_latencies.append(latency_s)
                if len(self._latencies) > 100_000:
                    del self._latencies[:50_000]

    def _drive_arm(self, side: ArmSide, frame: OperatorFrame | None, verdict: InputVerdict, now: float) -> GateDecision:
        arm = self._state.arms[side]
        q_prop, gripper = None, None
        if verdict.admitted and frame is not None:
            with self.timer.section("retarget"):
                try:
                    out = self.retargeter.retarget(frame, side, arm)
                    q_prop, gripper = out.q_target_rad, out.gripper_closed
                except Exception as exc:  # a model bug must stop the arm visibly, not kill the loop thread
                    self.gate.estop(f"retargeter {self.retargeter.name!r} failed on the {side} arm: {exc!r}")
                    verdict = InputVerdict("estop", f"e-stop: retargeter failed ({exc!r}); reset to resume")
        else:
            self.retargeter.reset(side)  # resume from wherever the robot is when the gate opens again
        with self.timer.section("gate"):
            decision = self.gate.decide(side, verdict, arm, now, q_prop, gripper)
        with self.timer.section("command"):
            try:
                self.robot.command(decision.command)
            except TeleopError as exc:  # the robot refused: latch, so a person looks before it moves again
                self.gate.estop(f"robot refused the {side} command: {exc}")
        return decision

    def _step_physics(self, now: float) -> None:
        dt_phys = self.robot.time_step_s
        if self._t_origin is None:
            self._t_origin = now - self.period_s  # the first tick advances one period
        due = int(round((now - self._t_origin) / dt_phys)) - self._steps_done
        n = min(max(due, 0), self.config.max_steps_per_tick)
        if due > n:
            self._dropped_steps += due - n
        self._steps_done += due if due > 0 else 0
        for _ in range(n):
            self.robot.step(1)
            # A frame that arrived during a step is served now, not after the whole tick (pybullet holds the
            # GIL while stepping, so this bounds the wait at one 240 Hz step).
            if self.config.wake_on_input and self.source.wait_new(0.0):
                self._control_pass(self.clock())

    def _apply_requests(self) -> None:
        while True:
            try:
                request = self._requests.get_nowait()
            except queue.Empty:
                return
            request()

    def _switch_source(self, source: OperatorSource) -> None:
        self.source = source
        self._last_frame = None
        self.retargeter.reset()

    def _switch_retargeter(self, retargeter: Retargeter) -> None:
        self.retargeter = retargeter
        retargeter.reset()

    def _resume(self) -> None:
        if self.gate.paused:
            self.gate.resume()
            self.retargeter.reset()

    def _reset_scene(self) -> None:
        self.robot.reset()
        self.retargeter.reset()
        self.gate.forget_command()
        self._state = self.robot.state()

    def _make_status(self, now: float, state: RobotState) -> LoopStatus:
        if self._ticks % _STATS_EVERY_TICKS == 1:  # percentiles cost ~0.3 ms: refresh a few times a second
            self._stage_ms = self.timer.summary()
            self._input_to_command_ms = latency_stats(np.array(self._recent_latencies))
        frame = self._last_frame
        arms = {}
        for side, decision in self._decisions.items():
            ctrl = None if frame is None else getattr(frame, side)
            squeeze = float(ctrl.squeeze) if ctrl is not None else 0.0
            arms[side] = ArmLoopStatus(
                decision.status, decision.reason, squeeze > self.config.deadman_threshold, decision.counters
            )
        return LoopStatus(
            tick=self._ticks,
            sim_time_s=state.sim_time_s,
            source=self.source.name,
            retargeter=self.retargeter.name,
            estop=self.gate.estopped,
            arms=arms,
            input_rate_hz=self._input_rate.rate_hz(now),
            input_age_ms=None if frame is None else (now - frame.t_s) * 1e3,
            loop_rate_hz=self._loop_rate.rate_hz(now),
            stage_ms=self._stage_ms,
            input_to_command_ms=self._input_to_command_ms,
            dropped_physics_steps=self._dropped_steps,
        )
