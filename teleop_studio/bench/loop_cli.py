"""``teleop-studio bench loop``: the control loop alone, then inside the full studio streaming to a client."""

from __future__ import annotations

from dataclasses import asdict

from teleop_studio.bench.console_loop import bench_console_loop
from teleop_studio.bench.loop import bench_loop
from teleop_studio.bench.report import machine_info, print_table, write_json


def main_bench_loop(cmd) -> None:  # cmd: cli.BenchLoopCommand
    duration = 1.0 if cmd.quick else cmd.duration_s
    alone = bench_loop(tuple(cmd.retargeters), duration_s=duration)
    results: dict[str, float | int | str] = {**machine_info(), **alone.as_flat_dict()}
    for client in cmd.console_clients:
        streamed = bench_console_loop(client, duration_s=duration, warmup_s=1.0 if cmd.quick else 3.0)
        results.update({f"console_{client}_{k}": v for k, v in asdict(streamed).items() if k != "client"})
    print_table(
        "bench loop (synthetic operator at 90 Hz; latency = frame in slot -> joint command handed to the robot)",
        results,
        note="goal: loop_hz >= 90 and ik_input_to_command_ms_p99 < 5 ms; console_* = same loop inside `serve`",
    )
    write_json(cmd.json, results)
