"""``teleop-studio bench retarget`` config; the work is imported in run so the CLI starts fast."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class BenchRetargetCommand:
    """Per-frame latency (median, p99) and batch throughput of every retargeter, on one core."""

    json: Path | None = None

    def run(self) -> None:
        raise NotImplementedError("being written")
