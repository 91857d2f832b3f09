"""``teleop-studio bench sim``: physics, kinematics and sensor rates on this machine, as a table and JSON.

Sensor rates come three ways: *alone* (back-to-back renders of one camera), *capacity together* (both
streams unthrottled in their 30:25 ratio while real physics runs in real time in this process, publishing
every step: a number >= the target means headroom), and *delivered* (streaming at the targets, as
``serve`` does, while physics runs in real time and a consumer copies frames out like the console).
"""

from __future__ import annotations

import threading
import time
from dataclasses import asdict, dataclass

import numpy as np

from teleop_studio.bench.physics import bench_physics
from teleop_studio.bench.report import machine_info, print_table, write_json
from teleop_studio.robot.description import ARM_SIDES
from teleop_studio.sensors import SensorRig, SensorRigConfig, bench_sensors
from teleop_studio.sim.world import SimWorld
from teleop_studio.types import SensorSnapshot

_CAPACITY_FACTOR = 4.0


@dataclass(frozen=True)
class RealtimeSensorRun:
    head_hz: float
    wrist_hz: float
    physics_steps_per_s: float
    physics_step_late_ms_p99: float


def _sweep_targets(world: SimWorld, t: float) -> None:
    phase = np.arange(7) * 0.7
    for side in ARM_SIDES:
        world.set_arm_targets(side, world.description.arm(side).neutral_rad + 0.25 * np.sin(2.0 * t + phase))


def moving_snapshots(world: SimWorld, count: int = 240) -> list[SensorSnapshot]:
    """Snapshots of both arms sweeping (every other physics step)."""
    world.reset()
    snapshots = []
    for _ in range(count):
        _sweep_targets(world, world.sim_time_s)
        world.step(2)
        snapshots.append(world.sensor_snapshot())
    return snapshots


def realtime_run(world: SimWorld, rig: SensorRig, duration_s: float, capacity: bool) -> RealtimeSensorRun:
    """Physics at 240 Hz wall-clock pace on this thread, publishing every step, while the rig streams."""
    head_hz, wrist_hz = rig.config.head_hz, rig.config.wrist_hz
    if capacity:
        rig.start_streaming(head_hz * _CAPACITY_FACTOR, wrist_hz * _CAPACITY_FACTOR, drop_late=False)
    else:
        rig.start_streaming()
    stop = threading.Event()

    def consume() -> None:  # the console copies frames out of shared memory at its redraw rate
        while not stop.is_set():
            rig.latest_frame()
            stop.wait(1 / 20)

    consumer = threading.Thread(target=consume, daemon=True)
    consumer.start()
    world.reset()
    dt = world.time_step_s
    lateness: list[float] = []
    time.sleep(0.3)
    counts0, start = rig.frame_counts(), time.perf_counter()
    steps = 0
    while (now := time.perf_counter()) - start < duration_s:
        due = start + steps * dt
        if now < due:
            time.sleep(due - now)
            continue
        lateness.append(now - due)
        _sweep_targets(world, world.sim_time_s)
        world.step()
        rig.publish(world.sensor_snapshot())
        steps += 1
    elapsed = time.perf_counter() - start
    counts1 = rig.frame_counts()
    stop.set()
    consumer.join(1.0)
    rig.stop_streaming()
    return RealtimeSensorRun(
        head_hz=(counts1[0] - counts0[0]) / elapsed,
        wrist_hz=(counts1[1] - counts0[1]) / elapsed,
        physics_steps_per_s=steps / elapsed,
        physics_step_late_ms_p99=float(np.percentile(lateness, 99) * 1e3),
    )


def run_bench_sim(repeats: int, seconds: float, backend: str) -> dict[str, float | int | str]:
    physics = bench_physics(repeats=repeats)
    config = SensorRigConfig(backend=backend)  # type: ignore[arg-type]
    with SimWorld("pick_and_place") as world:
        snapshots = moving_snapshots(world)
        sensors = bench_sensors(world.scene.objects, snapshots, duration_s=seconds, config=config)
        with SensorRig(world.scene.objects, config) as rig:
            capacity = realtime_run(world, rig, seconds, capacity=True)
            delivered = realtime_run(world, rig, seconds, capacity=False)
    results: dict[str, float | int | str] = {**machine_info(), **asdict(physics)}
    results.update(
        renderer_backend=sensors.backend,
        head_mesh_ratio=sensors.mesh_ratio,
        wrist_mesh_ratio=sensors.wrist_mesh_ratio,
        head_camera_hz=sensors.head_camera_hz,
        wrist_camera_hz=sensors.wrist_camera_hz,
        all_sensors_head_hz=capacity.head_hz,
        all_sensors_wrist_hz=capacity.wrist_hz,
        all_sensors_physics_steps_per_s=capacity.physics_steps_per_s,
        all_sensors_physics_step_late_ms_p99=capacity.physics_step_late_ms_p99,
        delivered_head_hz=delivered.head_hz,
        delivered_wrist_hz=delivered.wrist_hz,
        delivered_physics_steps_per_s=delivered.physics_steps_per_s,
        delivered_physics_step_late_ms_p99=delivered.physics_step_late_ms_p99,
        publisher_thread_all_sensors_head_hz=sensors.all_sensors_head_hz,
        publisher_thread_all_sensors_wrist_hz=sensors.all_sensors_wrist_hz,
        points_per_cloud=sensors.points_per_cloud,
        depth_error_robot_mm=sensors.depth_error_robot_mm,
        **{f"render_stage_{k}_ms": v for k, v in sensors.stage_ms.items()},
    )
    return results


def main_bench_sim(cmd) -> None:  # cmd: cli.BenchSimCommand (not imported: the CLI imports us lazily)
    repeats, seconds = (2, 1.0) if cmd.quick else (cmd.repeats, cmd.seconds_per_sensor_run)
    results = run_bench_sim(repeats, seconds, cmd.backend)
    print_table(
        "bench sim (medians; rates in Hz; camera 'all together' = capacity with physics in real time)",
        results,
        note="targets: physics_realtime_factor >= 10, head >= 30 Hz, each wrist >= 25 Hz",
    )
    write_json(cmd.json, results)
