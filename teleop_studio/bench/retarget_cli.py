"""``teleop-studio bench retarget`` config; the work is imported in run so the CLI starts fast."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class BenchRetargetCommand:
    """Per-frame latency (median, p99) and batch throughput of every retargeter, on one core."""

    json: Path | None = None
    frames: int = 1000
    retargeters: tuple[str, ...] = ()  # empty: every registered retargeter

    def run(self) -> None:
        from teleop_studio.bench.report import machine_info, print_table, write_json
        from teleop_studio.bench.retarget import bench_retarget

        results = {**machine_info(), **bench_retarget(self.frames, self.retargeters or None)}
        print_table(
            "bench retarget (one core; synthetic operator frames)",
            results,
            note="deep goal: one frame < 0.2 ms (deep_frame_median_ms is the whole retarget call)",
        )
        write_json(self.json, results)
