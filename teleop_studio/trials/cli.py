"""``teleop-studio trial`` config; imports stay cheap so the CLI starts fast (work is imported in run)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal

from teleop_studio.errors import TeleopError


class TrialCommandError(TeleopError, ValueError):
    """The trial command was given settings that cannot run."""


@dataclass(frozen=True)
class TrialCommand:
    """Pick-and-place trials (Table IV): simulated teleoperators drive each retargeter through the full pipeline.

    Retargeters are registry names (``teleop_studio.models.registry``) or the references ``constant`` and
    ``trainer``; comma-separated or space-separated. Writes OUT/results.json and OUT/table_iv.md.
    """

    retargeters: tuple[str, ...] = ("linear", "svr-rbf", "deep")
    operators: int = 2
    trials: int = 5  # per retargeter and operator
    out: Path = Path("out/trials")
    executor: Literal["process", "ray"] = "process"
    workers: int | None = None  # default: one per CPU core
    record: bool = False  # an MCAP per trial under OUT/recordings
    seed: int = 0
    time_limit_s: float = 60.0
    progress: bool = True

    def __post_init__(self) -> None:
        names = tuple(n.strip() for item in self.retargeters for n in item.split(",") if n.strip())
        object.__setattr__(self, "retargeters", names)  # accept "a,b,c" as well as "a b c"
        if not names:
            raise TrialCommandError("--retargeters is empty: name at least one, e.g. --retargeters ik,trainer")
        if len(set(names)) != len(names):
            raise TrialCommandError(f"--retargeters lists a name twice: {list(names)}")
        if not 1 <= self.operators <= 100 or not 1 <= self.trials <= 1000:
            raise TrialCommandError(f"--operators {self.operators} --trials {self.trials}: use 1..100 and 1..1000")
        if self.workers is not None and self.workers < 1:
            raise TrialCommandError(f"--workers {self.workers}: use at least 1 (or leave it out for one per core)")
        if not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise TrialCommandError(f"--time-limit-s {self.time_limit_s}: use a positive number (the seed's is 60)")

    def run(self) -> None:
        import time

        from teleop_studio.models.registry import RETARGETERS  # noqa: I001  (heavy: torch, scikit-learn)
        from teleop_studio.trials.reference_retargeters import REFERENCE_RETARGETERS
        from teleop_studio.trials.schedule import plan_trials, run_trials
        from teleop_studio.trials.simulated_operator import make_operators
        from teleop_studio.trials.table import SYNTHETIC_NOTE, write_outputs

        valid = sorted(RETARGETERS) + list(REFERENCE_RETARGETERS)
        unknown = [n for n in self.retargeters if n not in valid]
        if unknown:
            raise TrialCommandError(f"unknown retargeter(s) {unknown}; choose from {valid}")
        operators = make_operators(self.operators, self.seed)
        record_dir = self.out / "recordings" if self.record else None
        specs = plan_trials(
            self.retargeters,
            operators,
            self.trials,
            seed=self.seed,
            time_limit_s=self.time_limit_s,
            record_dir=record_dir,
        )
        print(f"{len(specs)} trials ({', '.join(self.retargeters)}) x {self.operators} operators; {SYNTHETIC_NOTE}")
        bar = _progress_bar(len(specs)) if self.progress else None
        start = time.perf_counter()

        def done(run: object) -> None:
            if bar is not None:
                bar.update(1)

        try:
            runs = run_trials(specs, self.executor, self.workers, on_done=done)
        finally:
            if bar is not None:
                bar.close()
        wall_s = time.perf_counter() - start
        runs = sorted(  # the table in the order asked for; each row keeps its place in the session (order_index)
            runs, key=lambda r: (self.retargeters.index(r.spec.retargeter), r.spec.operator.index, r.spec.trial_index)
        )
        config = {k: str(v) if isinstance(v, Path) else v for k, v in asdict(self).items()}
        config["operator_names"] = [op.name for op in operators]
        print(write_outputs(self.out, runs, config, wall_s))
        sim_s = sum(r.sim_s for r in runs)
        print(
            f"wall {wall_s:.1f} s for {sim_s:.0f} s of simulated trials: {sim_s / wall_s:.1f}x real time; "
            f"wrote {self.out / 'results.json'} and {self.out / 'table_iv.md'}"
        )


def _progress_bar(total: int):  # type: ignore[no-untyped-def]  # tqdm's type is not worth importing here
    from tqdm import tqdm

    return tqdm(total=total, unit="trial", desc="trials")
