"""Control-loop benchmark: loop rate and input-to-command latency with a synthetic operator at ~90 Hz.

A producer thread writes frames into a :class:`LatestFrameSlot` as the WebXR gateway would (both hands
circling 5 cm, deadman held), while the real-time loop runs retarget -> gate -> ``SimWorld`` -> physics.
Latency is measured from the moment a frame is put in the slot (its ``t_s``) to the moment the joint command
has been handed to the robot, on ``time.monotonic``. ``on_tick`` and ``background`` let the console run the
same bench while it streams to a browser (render load included).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from teleop_studio.control.loop import ControlLoop, LoopConfig, SteppedRobot, TickHook
from teleop_studio.control.timing import latency_stats
from teleop_studio.models.registry import make_retargeter
from teleop_studio.operators.source import SlotSource
from teleop_studio.types import ControllerInput, OperatorFrame, Pose

_HEAD = Pose(np.array([0.0, 0.0, 1.6]), np.array([1.0, 0.0, 0.0, 0.0]))
_HANDS = {"left": np.array([0.35, 0.25, 1.15]), "right": np.array([0.35, -0.25, 1.15])}


@dataclass(frozen=True)
class RetargeterLoopBench:
    retargeter: str
    loop_hz: float
    input_hz: float
    ticks: int
    input_to_command_ms_p50: float
    input_to_command_ms_p99: float
    input_to_command_ms_max: float
    stage_p99_ms: dict[str, float] = field(default_factory=dict)
    dropped_physics_steps: int = 0


@dataclass(frozen=True)
class LoopBench:
    target_rate_hz: float
    input_rate_hz: float
    duration_s: float
    results: dict[str, RetargeterLoopBench]

    @property
    def loop_hz(self) -> float:
        """The slowest retargeter's loop rate: what the console can promise."""
        return min(r.loop_hz for r in self.results.values())

    def as_flat_dict(self) -> dict[str, float | int]:
        """``loop_hz`` plus ``<retargeter>_<metric>`` keys, for ``teleop-studio bench loop --json``."""
        flat: dict[str, float | int] = {
            "loop_hz": self.loop_hz,
            "target_rate_hz": self.target_rate_hz,
            "input_rate_hz": self.input_rate_hz,
            "duration_s": self.duration_s,
        }
        for name, r in self.results.items():
            flat[f"{name}_loop_hz"] = r.loop_hz
            flat[f"{name}_input_hz"] = r.input_hz
            flat[f"{name}_ticks"] = r.ticks
            flat[f"{name}_input_to_command_ms_p50"] = r.input_to_command_ms_p50
            flat[f"{name}_input_to_command_ms_p99"] = r.input_to_command_ms_p99
            flat[f"{name}_input_to_command_ms_max"] = r.input_to_command_ms_max
            flat[f"{name}_dropped_physics_steps"] = r.dropped_physics_steps
            for stage, p99 in r.stage_p99_ms.items():
                flat[f"{name}_stage_{stage}_ms_p99"] = p99
        return flat


def synthetic_frame(sequence: int, t_s: float, phase_s: float) -> OperatorFrame:
    """Both hands circling 5 cm at 0.5 Hz in the sagittal plane, deadman held, gripper open."""
    w = 2 * math.pi * 0.5 * phase_s
    offset = 0.05 * np.array([math.cos(w) - 1.0, 0.0, math.sin(w)])
    hands = {
        side: ControllerInput(Pose(p + offset, np.array([1.0, 0.0, 0.0, 0.0])), trigger=0.0, squeeze=1.0)
        for side, p in _HANDS.items()
    }
    return OperatorFrame(t_s=t_s, sequence=sequence, source="scripted", head=_HEAD, **hands)


def produce_synthetic_frames(source: SlotSource, rate_hz: float, stop: threading.Event) -> None:
    period, start, seq = 1.0 / rate_hz, time.monotonic(), 0
    while not stop.is_set():
        now = time.monotonic()
        source.slot.put(synthetic_frame(seq, now, now - start))
        seq += 1
        stop.wait(max(0.0, start + seq * period - time.monotonic()))


def bench_loop(
    retargeters: tuple[str, ...] = ("ik",),
    *,
    duration_s: float = 3.0,
    input_rate_hz: float = 90.0,
    rate_hz: float = 120.0,
    scene: str = "pick_and_place",
    world: SteppedRobot | None = None,
    on_tick: TickHook | None = None,
    background: Callable[[threading.Event], None] | None = None,
) -> LoopBench:
    """Run the real-time loop for ``duration_s`` per retargeter and measure it.

    ``world``: an existing world (the console's) instead of a fresh ``SimWorld(scene)``. ``on_tick`` runs in
    the loop thread after every tick; ``background(stop_event)`` runs in an extra thread for the duration
    (e.g. streaming state to a browser) and must return once ``stop_event`` is set.
    """
    from teleop_studio.sim.world import SimWorld  # pybullet only when a world is actually built

    own_world = world is None
    robot: SteppedRobot = SimWorld(scene) if world is None else world
    results = {}
    try:
        for name in retargeters:
            robot.reset()
            source = SlotSource("synthetic")
            loop = ControlLoop(robot, source, make_retargeter(name), LoopConfig(rate_hz=rate_hz), on_tick=on_tick)
            stop = threading.Event()
            threads = [
                threading.Thread(target=produce_synthetic_frames, args=(source, input_rate_hz, stop), daemon=True)
            ]
            if background is not None:
                threads.append(threading.Thread(target=background, args=(stop,), daemon=True))
            for t in threads:
                t.start()
            try:
                loop.run(duration_s=0.3)  # warm-up: first IK solves, caches, thread start
                ticks0, t0, n_lat0 = loop.status().tick, time.monotonic(), len(loop.latencies_s())  # type: ignore[union-attr]
                loop.run(duration_s=duration_s)
                elapsed = time.monotonic() - t0
            finally:
                stop.set()
                for t in threads:
                    t.join(2.0)
            status = loop.status()
            assert status is not None
            lat = latency_stats(loop.latencies_s()[n_lat0:])
            assert lat is not None, "the synthetic operator produced no frames"
            results[name] = RetargeterLoopBench(
                retargeter=name,
                loop_hz=(status.tick - ticks0) / elapsed,
                input_hz=lat.count / elapsed,
                ticks=status.tick - ticks0,
                input_to_command_ms_p50=lat.median_ms,
                input_to_command_ms_p99=lat.p99_ms,
                input_to_command_ms_max=lat.max_ms,
                stage_p99_ms={k: v.p99_ms for k, v in loop.timer.summary().items()},
                dropped_physics_steps=status.dropped_physics_steps,
            )
    finally:
        if own_world:
            robot.close()  # type: ignore[attr-defined]
    return LoopBench(target_rate_hz=rate_hz, input_rate_hz=input_rate_hz, duration_s=duration_s, results=results)
