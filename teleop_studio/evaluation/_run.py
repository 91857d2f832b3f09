"""``teleop-studio evaluate correspondence``: load, fit every fold in parallel, score, write the report."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from teleop_studio.data.dataset import DatasetError, DemonstratorArrays
from teleop_studio.evaluation._figure import write_figure4
from teleop_studio.evaluation._folds import FitOutcome, WorkerPool, run_task
from teleop_studio.evaluation._protocol import (
    build_tasks,
    check_demonstrators,
    choose_held_out,
    collect,
    cv_demonstrators,
    load_side,
    read_data_summary,
)
from teleop_studio.evaluation._report import RunInfo, json_safe, results_dict, write_tables
from teleop_studio.evaluation._scores import ArmScores, score_arm
from teleop_studio.evaluation.cli import EvaluateCorrespondenceCommand


def evaluate_correspondence(cmd: EvaluateCorrespondenceCommand) -> dict[str, Any]:
    """Run the seed's protocol on ``cmd.data``; write ``cmd.out``; return what ``results.json`` holds."""
    from tqdm import tqdm

    from teleop_studio.models.correspondence import MODEL_LABELS
    from teleop_studio.models.correspondence.deep import DeepConfig

    start = time.perf_counter()
    data_dir = Path(cmd.data)
    if not data_dir.is_dir():
        raise DatasetError(f"{data_dir} is not a directory; run `teleop-studio synth correspondence --out DIR` first")
    summary = read_data_summary(data_dir)
    if summary.sessions == 0:
        raise DatasetError(f"no .mcap sessions in {data_dir}; run `teleop-studio synth correspondence --out DIR`")
    kind = "SYNTHETIC" if summary.synthetic else "recorded"
    print(f"evaluating {list(cmd.kinds)} on {summary.sessions} {kind} sessions in {data_dir} ({cmd.workers} workers)")
    max_epochs = cmd.max_epochs or DeepConfig().max_epochs
    with WorkerPool(cmd.workers) as pool:
        loaded: list[list[DemonstratorArrays]] = pool.map(load_side, [(data_dir, side) for side in cmd.arms])
        by_side: dict[str, list[DemonstratorArrays]] = dict(zip(cmd.arms, loaded))
        for side, demonstrators in by_side.items():
            check_demonstrators(side, demonstrators, data_dir)
        held_out = choose_held_out(by_side, cmd.held_out)
        tasks = [
            task
            for side, demonstrators in by_side.items()
            for task in build_tasks(
                side, demonstrators, held_out, cmd.kinds, cmd.trajectory_poses, cmd.seed, max_epochs
            )
        ]
        tasks.sort(key=lambda t: -t.cost)  # longest first, so the last tasks to finish are short ones
        with tqdm(total=len(tasks), desc="fits", unit="task", disable=not cmd.progress) as bar:

            def done(outcomes: list[FitOutcome]) -> None:
                bar.update(1)
                bar.set_postfix_str(f"{outcomes[0].side} {outcomes[0].fold} {'+'.join(o.kind for o in outcomes)}")

            results = pool.map(run_task, tasks, done)
    outcomes = [o for result in results for o in result]
    arms = [
        score_arm(collect(side, by_side[side], held_out, cmd.trajectory_poses, outcomes), cmd.kinds)
        for side in cmd.arms
    ]
    run = RunInfo(
        data_dir=data_dir,
        sessions=summary.sessions,
        synthetic_sessions=summary.synthetic_sessions,
        held_out=held_out,
        cv_demonstrators={s: tuple(d.name for d in cv_demonstrators(by_side[s], held_out)) for s in cmd.arms},
        n_samples={s: sum(len(d.inputs) for d in by_side[s]) for s in cmd.arms},
        kinds=tuple(cmd.kinds),
        labels=dict(MODEL_LABELS),
        workers=cmd.workers,
        seed=cmd.seed,
        deep_max_epochs=max_epochs,
        trajectory_poses=cmd.trajectory_poses,
        cpu_count=os.cpu_count() or 1,
        evaluation_s=0.0,
    )
    return _write(cmd.out, run, arms, start)


def _write(out_dir: Path, run: RunInfo, arms: Sequence[ArmScores], start: float) -> dict[str, Any]:
    from dataclasses import replace

    out_dir.mkdir(parents=True, exist_ok=True)
    figures = [
        write_figure4(out_dir / f"figure4_{a.side}.png", a, run.labels, run.held_out, run.synthetic) for a in arms
    ]
    run = replace(run, evaluation_s=time.perf_counter() - start)
    results = {key: json_safe(value) for key, value in results_dict(run, arms).items()}
    (out_dir / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    tables = write_tables(out_dir, run, arms)
    print(tables)
    written = ["results.json", "table_i.md", "table_ii.md", "table_iii.md", "significance.md", "tables.md"]
    print(f"wrote {', '.join(written)} and {', '.join(p.name for p in figures)} to {out_dir} "
          f"in {run.evaluation_s:.1f} s")  # fmt: skip
    return results
