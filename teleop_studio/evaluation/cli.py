"""``teleop-studio evaluate ...`` configs; imports stay cheap so the CLI starts fast (work is imported in run)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal, get_args

from teleop_studio.evaluation._errors import EvaluationError

ModelKind = Literal["linear", "krr-poly2", "krr-rbf", "svr-poly2", "svr-poly3", "svr-rbf", "deep"]
ArmName = Literal["left", "right"]
ALL_KINDS: tuple[ModelKind, ...] = get_args(ModelKind)  # the seed's Table I order (== MODEL_KINDS, tested)


@dataclass(frozen=True)
class EvaluateCorrespondenceCommand:
    """Tables I-III and Figure 4 of the correspondence seed: leave-one-demonstrator-out over DIR's sessions."""

    data: Path
    out: Path = Path("out/correspondence")
    kinds: tuple[ModelKind, ...] = ALL_KINDS
    arms: tuple[ArmName, ...] = ("left", "right")
    held_out: str | None = None  # the offline experiment's person; default: the last demonstrator by name
    workers: int = 2  # processes fitting folds in parallel
    max_epochs: int | None = None  # the deep network's epoch cap; default: DeepConfig's
    trajectory_poses: int = 2500  # the held-out trajectory's length (the seed's 2,500 poses)
    seed: int = 0
    progress: bool = True

    def __post_init__(self) -> None:
        if not self.kinds or len(set(self.kinds)) != len(self.kinds):
            raise EvaluationError(f"--kinds {list(self.kinds)}: give each model once, from {list(ALL_KINDS)}")
        if not self.arms or len(set(self.arms)) != len(self.arms):
            raise EvaluationError(f"--arms {list(self.arms)}: give 'left', 'right' or both, each once")
        if self.workers < 1:
            raise EvaluationError(f"--workers {self.workers}: use at least 1 (folds then run in this process)")
        if self.max_epochs is not None and self.max_epochs < 1:
            raise EvaluationError(f"--max-epochs {self.max_epochs}: use at least 1, or leave it out for the default")
        if self.trajectory_poses < 10:
            raise EvaluationError(f"--trajectory-poses {self.trajectory_poses}: use at least 10 (the seed uses 2500)")

    def run(self) -> None:
        from teleop_studio.evaluation._run import evaluate_correspondence

        evaluate_correspondence(self)


@dataclass(frozen=True)
class EvaluateCoverageCommand:
    """How often the default synthetic demonstrations put the right gripper where the pick-and-place trial
    happens (above A, at A, at B), and how high above the table it usually is; --out writes the JSON."""

    out: Path | None = None

    def run(self) -> None:
        from teleop_studio.evaluation.coverage import evaluate_coverage

        evaluate_coverage("right", self.out)
