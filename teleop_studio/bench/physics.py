"""Physics and kinematics speed: steps per second with the arms idle and commanded, FK batch timings."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from teleop_studio.robot.description import ARM_SIDES
from teleop_studio.robot.kinematics import arm_kinematics
from teleop_studio.sim.world import SimWorld


@dataclass(frozen=True)
class PhysicsBench:
    physics_rate_hz: float
    physics_steps_per_s_idle: float
    physics_steps_per_s_moving: float
    physics_realtime_factor: float  # moving steps/s divided by the physics rate
    fk_batch1_ms: float
    fk_batch10000_ms: float
    jacobian_batch1_ms: float


def _steps_per_s(world: SimWorld, n_steps: int, moving: bool) -> float:
    neutral = {s: world.description.arm(s).neutral_rad for s in ARM_SIDES}
    phase = np.arange(7) * 0.7
    start = time.perf_counter()
    for _ in range(n_steps):
        if moving:
            t = world.sim_time_s
            for side in ARM_SIDES:
                # Both arms sweep +-0.25 rad about neutral: every joint moves, every step gets a new command.
                world.set_arm_targets(side, neutral[side] + 0.25 * np.sin(2.0 * t + phase))
        world.step()
    return n_steps / (time.perf_counter() - start)


def _median_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times) * 1e3)


def bench_physics(repeats: int = 5, steps_per_repeat: int = 480, scene: str = "pick_and_place") -> PhysicsBench:
    with SimWorld(scene) as world:
        world.step(60)
        idle = [_steps_per_s(world, steps_per_repeat, moving=False) for _ in range(repeats)]
        world.reset()
        moving = [_steps_per_s(world, steps_per_repeat, moving=True) for _ in range(repeats)]
        rate = 1.0 / world.time_step_s
    kin = arm_kinematics("right")
    rng = np.random.default_rng(0)
    q1 = kin.spec.neutral_rad
    q_big = rng.uniform(kin.spec.lower_rad, kin.spec.upper_rad, size=(10_000, 7))
    kin.forward(q_big)  # warm-up
    return PhysicsBench(
        physics_rate_hz=rate,
        physics_steps_per_s_idle=float(np.median(idle)),
        physics_steps_per_s_moving=float(np.median(moving)),
        physics_realtime_factor=float(np.median(moving) / rate),
        fk_batch1_ms=_median_ms(lambda: kin.forward(q1), repeats=200),
        fk_batch10000_ms=_median_ms(lambda: kin.forward(q_big), repeats=max(3, repeats)),
        jacobian_batch1_ms=_median_ms(lambda: kin.jacobian(q1), repeats=200),
    )
