"""The control loop end to end with a real SimWorld, stepped by hand on a fake clock (faster than real time)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from teleop_studio.control import ControlLoop, LoopConfig, LoopConfigError
from teleop_studio.models import IkRetargeter
from teleop_studio.operators.source import SlotSource
from teleop_studio.sim.world import SimWorld
from teleop_studio.types import ControllerInput, OperatorFrame, Pose

PERIOD = 1.0 / 120.0
HEAD = Pose(np.array([0.0, 0.0, 1.6]), np.array([1.0, 0.0, 0.0, 0.0]))
HAND0 = np.array([0.35, -0.25, 1.15])


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture(scope="module")
def world():
    with SimWorld("pick_and_place") as w:
        yield w


@pytest.fixture
def rig(world):
    world.reset()
    clock, source = FakeClock(), SlotSource("scripted")
    loop = ControlLoop(world, source, IkRetargeter(), LoopConfig(rate_hz=120.0), clock=clock)
    return loop, source, clock


def put(source: SlotSource, clock: FakeClock, seq: int, pos, squeeze=1.0) -> None:
    ctrl = ControllerInput(Pose(np.asarray(pos, dtype=float), np.array([1.0, 0, 0, 0])), trigger=0.0, squeeze=squeeze)
    source.slot.put(OperatorFrame(t_s=clock.t, sequence=seq, source="scripted", head=HEAD, right=ctrl))


def test_right_hand_forward_moves_the_simulated_gripper_forward(rig, world):
    loop, source, clock = rig
    p0 = world.state().arms["right"].T_base_ee[:3, 3]
    for i in range(180):
        put(source, clock, i, HAND0 + [0.1 * min(1.0, i / 60), 0, 0])
        status = loop.tick()
        clock.t += PERIOD
    assert status.arms["right"].status == "active", status.arms["right"].reason
    assert status.arms["left"].status == "hold_no_input"
    assert abs(status.sim_time_s - 180 * PERIOD) < 1e-9  # sim time tracks the clock: 2 physics steps per tick
    p1 = world.state().arms["right"].T_base_ee[:3, 3]
    np.testing.assert_allclose(p1 - p0, [0.1, 0.0, 0.0], atol=0.015)
    assert set(status.stage_ms) >= {"read", "admit", "retarget", "gate", "command", "physics"}


def test_stale_source_holds_within_250ms_of_sim_time(rig, world):
    loop, source, clock = rig
    for i in range(30):
        put(source, clock, i, HAND0 + [0.002 * i, 0, 0])
        loop.tick()
        clock.t += PERIOD
    held_target = world.arm_targets("right")
    t_last_frame = clock.t - PERIOD
    sim_at_last_frame = world.sim_time_s
    while loop.tick().arms["right"].status != "hold_stale":
        assert clock.t - t_last_frame < 0.25 + PERIOD + 1e-9
        clock.t += PERIOD
    assert world.sim_time_s - sim_at_last_frame <= 0.25 + 2 * PERIOD
    status = loop.status()
    assert status is not None and "stale" in status.arms["right"].reason
    np.testing.assert_allclose(world.arm_targets("right"), held_target, atol=0.05)  # held, no jump
    before = world.arm_targets("right")
    for _ in range(10):
        clock.t += PERIOD
        loop.tick()
    np.testing.assert_allclose(world.arm_targets("right"), before)


def test_estop_request_latches_until_reset(rig):
    loop, source, clock = rig
    loop.request_estop("test")
    for i in range(5):
        put(source, clock, i, HAND0)
        status = loop.tick()
        clock.t += PERIOD
        assert status.estop and status.arms["right"].status == "estop"
    loop.request_reset_estop()
    put(source, clock, 99, HAND0)
    assert loop.tick().arms["right"].status == "active"


def test_scene_reset_and_retargeter_switch_requests(rig, world):
    loop, source, clock = rig
    for i in range(20):
        put(source, clock, i, HAND0 + [0.005 * i, 0, 0])
        loop.tick()
        clock.t += PERIOD
    loop.request_scene_reset()
    loop.request_retargeter(IkRetargeter())
    clock.t += PERIOD
    status = loop.tick()
    assert status.sim_time_s < 0.05
    np.testing.assert_allclose(world.arm_targets("left"), world.description.arm("left").neutral_rad)


def test_threaded_mode_runs_and_stops(world):
    world.reset()
    source = SlotSource("scripted")
    loop = ControlLoop(world, source, IkRetargeter())
    loop.start()
    time.sleep(0.3)
    loop.stop()
    status = loop.status()
    assert status is not None and status.tick > 10 and status.loop_rate_hz > 0
    assert status.arms["right"].status == "hold_no_input"


def test_rate_faster_than_physics_is_refused(world):
    with pytest.raises(LoopConfigError, match="faster than the physics rate"):
        ControlLoop(world, SlotSource(), IkRetargeter(), LoopConfig(rate_hz=500.0))


def test_bench_loop_smoke_reports_rate_and_latency(world):
    from teleop_studio.bench.loop import bench_loop

    ticks = []
    flat = bench_loop(duration_s=0.3, world=world, on_tick=lambda s: ticks.append(s.tick)).as_flat_dict()
    assert flat["loop_hz"] > 0 and flat["ik_input_hz"] > 0 and ticks
    assert 0 < flat["ik_input_to_command_ms_p50"] <= flat["ik_input_to_command_ms_p99"]


def test_a_failing_tick_latches_the_estop_and_reports_instead_of_killing_the_thread(world):
    world.reset()
    source = SlotSource("scripted")
    loop = ControlLoop(world, source, IkRetargeter(), LoopConfig(rate_hz=120.0))

    def broken_hook(status) -> None:
        raise RuntimeError("renderer went away")

    loop.on_tick = broken_hook
    loop.start()
    try:
        deadline = time.monotonic() + 5.0
        while loop.thread_alive() and time.monotonic() < deadline:
            time.sleep(0.02)
        alive, error = loop.health()
        assert not alive and error is not None and "STOPPED" in error and "renderer went away" in error
        assert loop.gate.estopped
    finally:
        loop.stop()


def test_gizmo_drags_while_released_do_not_replay_as_a_walk():
    from teleop_studio.operators.gizmo import GizmoSource

    gizmo = GizmoSource(clock=lambda: 0.0)
    far = np.array([1.0, -0.5, 1.0])
    gizmo.set_hand_target("right", far, np.array([1.0, 0, 0, 0]))
    np.testing.assert_allclose(gizmo.latest().right.grip.position_m, far)  # released: report the handle as is
    gizmo.set_deadman("right", True)
    gizmo.set_hand_target("right", far + [0.1, 0, 0], np.array([1.0, 0, 0, 0]))
    step = gizmo.latest().right.grip.position_m - far
    assert 0.0 < step[0] <= gizmo.max_step_m + 1e-12  # held: walk toward the handle in bounded steps
