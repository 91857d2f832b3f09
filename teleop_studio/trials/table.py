"""Table IV from trial runs: success rate, average time and spread per retargeter, next to the seed's.

Every number here is from simulated operators driving models trained on synthetic data; the tables say
so. ``mean_time_s`` averages successful trials only (the seed's "average time" can only mean that: a
failed trial has no completion time); failures count in ``success_rate`` and in the outcome counts.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from teleop_studio.trials.runner import TrialRun
from teleop_studio.trials.trial import TRIAL_OUTCOMES

SEED_TABLE_IV: dict[str, tuple[float, float]] = {  # retargeter -> (success rate %, average time s)
    "linear": (60.0, 56.0),
    "svr-rbf": (70.0, 50.0),
    "deep": (80.0, 41.0),
}
SYNTHETIC_NOTE = (
    "SIMULATED operators (teleop_studio.trials.simulated_operator) on models trained on SYNTHETIC "
    "demonstrations (teleop_studio.data.synthetic_correspondence); not the seed's people or data"
)


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate (sane at 0 and n successes, unlike the normal one)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def _stats(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"mean": None, "std": None, "median": None, "min": None, "max": None}
    a = np.asarray(values)
    return {
        "mean": float(a.mean()),
        "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
        "median": float(np.median(a)),
        "min": float(a.min()),
        "max": float(a.max()),
    }


def summarize(runs: Sequence[TrialRun]) -> dict[str, dict[str, float | int | None]]:
    """Per retargeter, in first-seen order: flat, self-describing keys (units in names)."""
    names = list(dict.fromkeys(r.spec.retargeter for r in runs))
    summary: dict[str, dict[str, float | int | None]] = {}
    for name in names:
        mine = [r for r in runs if r.spec.retargeter == name]
        n = len(mine)
        wins = [r for r in mine if r.result.success]
        low, high = wilson_interval(len(wins), n)
        times = _stats([r.result.time_s for r in wins])
        outcomes = Counter(r.result.outcome for r in mine)
        row: dict[str, float | int | None] = {
            "n_trials": n,
            "n_success": len(wins),
            "success_rate": len(wins) / n if n else 0.0,
            "success_rate_ci95_low": low,
            "success_rate_ci95_high": high,
            "mean_time_s": times["mean"],  # successful trials only
            "std_time_s": times["std"],
            "median_time_s": times["median"],
            "min_time_s": times["min"],
            "max_time_s": times["max"],
        }
        row.update({f"n_{o}": outcomes.get(o, 0) for o in TRIAL_OUTCOMES})
        for key, values in (
            ("mean_path_length_m", [r.result.metrics.path_length_m for r in mine]),
            ("mean_grasp_attempts", [float(r.result.metrics.grasp_attempts) for r in mine]),
            ("mean_min_box_distance_m", [r.result.metrics.min_box_distance_m for r in mine]),
            ("mean_velocity_clamps", [float(r.result.metrics.velocity_clamps) for r in mine]),
            ("mean_joint_limit_clamps", [float(r.result.metrics.joint_limit_clamps) for r in mine]),
        ):
            finite = [v for v in values if math.isfinite(v)]
            row[key] = float(np.mean(finite)) if finite else None
        for operator in dict.fromkeys(r.spec.operator.name for r in mine):
            theirs = [r for r in mine if r.spec.operator.name == operator]
            row[f"success_rate_{operator}"] = sum(r.result.success for r in theirs) / len(theirs)
        summary[name] = row
    return summary


def results_document(runs: Sequence[TrialRun], config: dict[str, object], wall_s: float) -> dict[str, object]:
    sim_s = float(sum(r.sim_s for r in runs))
    return {
        "note": SYNTHETIC_NOTE,
        "mean_time_s_is_over": "successful trials only",
        "config": config,
        "wall_s": wall_s,
        "simulated_s": sim_s,
        "speedup_over_real_time": sim_s / wall_s if wall_s > 0 else None,
        "retargeters": summarize(runs),
        "seed_table_iv": {k: {"success_rate": v[0] / 100, "mean_time_s": v[1]} for k, v in SEED_TABLE_IV.items()},
        "trials": [r.to_row() for r in runs],
    }


def _fmt(value: float | int | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def table_iv_markdown(runs: Sequence[TrialRun]) -> str:
    """The seed's Table IV layout, our numbers beside theirs."""
    summary = summarize(runs)
    operators = len({r.spec.operator.name for r in runs})
    trials = max((r.spec.trial_index for r in runs), default=-1) + 1
    limits = sorted({r.spec.time_limit_s for r in runs})
    lines = [
        "# Table IV: success rate of the pick & place experiment",
        "",
        f"{SYNTHETIC_NOTE}. {operators} operator(s) x {trials} trial(s) per model, "
        f"{'/'.join(f'{t:g}' for t in limits)} s limit. "
        "Average time is over successful trials only (± sample std); the interval is the 95 % Wilson interval.",
        "",
        "| Model | Success rate (%) | 95 % CI (%) | Average time (s) | Trials | Outcomes | Seed: success (%) | "
        "Seed: time (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, row in summary.items():
        rate = row["success_rate"]
        assert isinstance(rate, float)
        low, high = row["success_rate_ci95_low"], row["success_rate_ci95_high"]
        assert isinstance(low, float) and isinstance(high, float)
        mean, std = row["mean_time_s"], row["std_time_s"]
        time_cell = "-" if mean is None else f"{mean:.1f} ± {_fmt(std, '.1f')}"
        outcomes = ", ".join(f"{o} {row[f'n_{o}']}" for o in TRIAL_OUTCOMES if row[f"n_{o}"])
        seed = SEED_TABLE_IV.get(name)
        lines.append(
            f"| {name} | {100 * rate:.0f} | {100 * low:.0f}-{100 * high:.0f} | {time_cell} | {row['n_trials']} | "
            f"{outcomes} | {'-' if seed is None else f'{seed[0]:.0f}'} | {'-' if seed is None else f'{seed[1]:.0f}'} |"
        )
    return "\n".join(lines) + "\n"


def write_outputs(out: Path, runs: Sequence[TrialRun], config: dict[str, object], wall_s: float) -> str:
    """``out/results.json`` and ``out/table_iv.md``; returns the Markdown."""
    out.mkdir(parents=True, exist_ok=True)
    document = results_document(runs, config, wall_s)
    (out / "results.json").write_text(json.dumps(document, indent=2, sort_keys=False, default=str) + "\n")
    markdown = table_iv_markdown(runs)
    (out / "table_iv.md").write_text(markdown)
    return markdown
