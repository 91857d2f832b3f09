"""``teleop-studio evaluate ...`` configs; imports stay cheap so the CLI starts fast (work is imported in run)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class EvaluateCorrespondenceCommand:
    """Tables I-III and Figure 4 of the correspondence seed: leave-one-demonstrator-out over DIR's sessions."""

    data: Path
    out: Path = Path("out/correspondence")

    def run(self) -> None:
        raise NotImplementedError("being written")  # replaced by the evaluation module
