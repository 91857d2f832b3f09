"""``teleop-studio trial`` config; imports stay cheap so the CLI starts fast (work is imported in run)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class TrialCommand:
    """Pick-and-place trials (Table IV): simulated teleoperators drive each retargeter through the full pipeline."""

    out: Path = Path("out/trials")

    def run(self) -> None:
        raise NotImplementedError("being written")  # replaced by the trials module
