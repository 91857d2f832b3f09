"""Recording benchmark: the real 120 Hz control loop with and without the background recorder.

The loop (``bench_loop``: retarget -> gate -> ``SimWorld`` -> physics) runs once alone and once while a
``Recorder`` takes every stream at the studio's rates in real time: state, commands and gate verdicts offered
from the loop's ``on_tick`` hook (as ``serve`` would), operator frames at ~90 Hz, a 20k-point head cloud at
20 Hz and two 320x200 wrist images at 25 Hz from a background thread (as the sensor worker would).
"""

from __future__ import annotations

import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from teleop_studio.bench.loop import bench_loop, synthetic_frame
from teleop_studio.control.safety_gate import GateDecision
from teleop_studio.control.status import LoopStatus
from teleop_studio.data.recorder import Recorder
from teleop_studio.data.recording import RecordingMetadata
from teleop_studio.robot import load_baxter
from teleop_studio.robot.description import ARM_SIDES
from teleop_studio.types import ArmCommand, PointCloud

_SIDES = ARM_SIDES


def _sensor_feed(recorder: Recorder, stop: threading.Event, n_points: int) -> None:
    """Operator frames at 90 Hz, cloud at 20 Hz, wrists at 25 Hz, on time.monotonic (the session clock)."""
    rng = np.random.default_rng(0)
    wrist = np.zeros((200, 320, 3), np.uint8)
    wrist[:, :, 0] = np.linspace(0, 255, 320, dtype=np.uint8)
    start, seq = time.monotonic(), 0
    next_cloud = next_wrist = start
    while not stop.is_set():
        now = time.monotonic()
        recorder.offer_operator_frame(synthetic_frame(seq, now, now - start))
        if now >= next_cloud:
            pts = rng.normal(size=(n_points, 3)).astype(np.float32)  # (N, 3) fresh, so compression is not flattered
            rgb = rng.integers(0, 255, (n_points, 3), dtype=np.uint8)  # (N, 3)
            recorder.offer_cloud(PointCloud(pts, rgb, now), now)
            next_cloud += 1 / 20
        if now >= next_wrist:
            for side in _SIDES:
                recorder.offer_wrist_image(side, wrist, now)
            next_wrist += 1 / 25
        seq += 1
        stop.wait(max(0.0, start + seq / 90 - time.monotonic()))


def bench_record(duration_s: float = 5.0, *, n_points: int = 20_000, out_dir: Path | None = None) -> dict[str, float]:
    """Flat results: loop rate without/with the recorder, bytes/s, writer CPU share, drops and counts."""
    from teleop_studio.sim.world import SimWorld  # pybullet only when the bench actually runs

    description = load_baxter()
    joint_names = {side: description.arm(side).joint_names for side in _SIDES}
    world = SimWorld("pick_and_place")
    recorder = Recorder(joint_names)

    def on_tick(status: LoopStatus) -> None:
        now = time.monotonic()
        state = world.state()
        recorder.offer_robot_state(state, now)
        for side in _SIDES:
            arm, gate = state.arms[side], status.arms[side]
            cmd = ArmCommand(side=side, q_target_rad=arm.q_rad, gripper_closed=arm.gripper_closed_cmd)
            recorder.offer_command(cmd, now)
            recorder.offer_gate(GateDecision(side, gate.status, gate.reason, cmd, gate.counters), now)

    with tempfile.TemporaryDirectory() as tmp:
        path = (out_dir or Path(tmp)) / "bench_record.mcap"
        try:
            baseline = bench_loop(("ik",), duration_s=duration_s, world=world)
            recorder.start(path, RecordingMetadata(scene="pick_and_place", retargeter="ik", params={"bench": "1"}))
            t0 = time.monotonic()
            loaded = bench_loop(
                ("ik",),
                duration_s=duration_s,
                world=world,
                on_tick=on_tick,
                background=lambda stop: _sensor_feed(recorder, stop, n_points),
            )
            stats = recorder.stop()
            wall_s = time.monotonic() - t0
        finally:
            if recorder.recording:
                recorder.stop()
            world.close()
        size = path.stat().st_size
    written = sum(stats.written.values())
    return {
        "duration_s": duration_s,
        "loop_hz_without_recorder": baseline.loop_hz,
        "loop_hz_with_recorder": loaded.loop_hz,
        "input_to_command_ms_p99_without_recorder": baseline.results["ik"].input_to_command_ms_p99,
        "input_to_command_ms_p99_with_recorder": loaded.results["ik"].input_to_command_ms_p99,
        "record_wall_s": wall_s,
        "record_bytes": float(size),
        "record_bytes_per_s": size / wall_s,
        "record_items_per_s": written / wall_s,
        "recorder_cpu_share": stats.writer_cpu_s / wall_s,
        "messages_dropped": float(stats.messages_dropped),
        "messages_decimated": float(sum(stats.decimated.values())),
        "recorder_error": float(stats.error is not None),
        **{f"written_{k}": float(v) for k, v in sorted(stats.written.items())},
    }


def main(duration_s: float = 5.0) -> None:
    for key, value in bench_record(duration_s).items():
        print(f"{key:45s} {value:12.3f}")


if __name__ == "__main__":
    main()
