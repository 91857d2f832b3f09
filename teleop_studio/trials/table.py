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
# What the rows that are not the seed's models are, printed under the table when present.
ROW_NOTES: dict[str, str] = {
    "constant": "always proposes Baxter's neutral pose: nothing the operator does moves the arm (must be 0 %)",
    "trainer": "the synthetic trainer's own mapping, exact, for the operator's body: the perfect correspondence "
    "the models learn",
    "ik": "clutched Cartesian IK, not a correspondence model: a different interface (the hand's motion and turn "
    "since the deadman was pressed move and turn the gripper by the same amounts; the arm's posture does not "
    "matter)",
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
            ("mean_approach_tilt_deg", _known([r.result.metrics.approach_tilt_deg for r in mine])),
        ):
            finite = [v for v in values if math.isfinite(v)]
            row[key] = float(np.mean(finite)) if finite else None
        for key, values in (
            ("median_min_box_distance_m", [r.result.metrics.min_box_distance_m for r in mine]),
            ("median_time_to_first_grasp_s", _known([r.result.metrics.time_to_first_grasp_s for r in mine])),
        ):
            finite = [v for v in values if math.isfinite(v)]
            row[key] = float(np.median(finite)) if finite else None
        row["n_with_a_grasp"] = sum(r.result.metrics.grasps > 0 for r in mine)
        failed_in = Counter(r.operator_phase for r in mine if not r.result.success)
        row.update({f"n_failed_in_phase_{phase}": n for phase, n in sorted(failed_in.items())})
        for operator in dict.fromkeys(r.spec.operator.name for r in mine):
            theirs = [r for r in mine if r.spec.operator.name == operator]
            row[f"success_rate_{operator}"] = sum(r.result.success for r in theirs) / len(theirs)
        summary[name] = row
    return summary


def _known(values: Sequence[float | None]) -> list[float]:
    return [v for v in values if v is not None]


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
    notes = [f"- `{name}`: {ROW_NOTES[name]}." for name in summary if name in ROW_NOTES]
    lines += ["", *notes] if notes else []
    lines += ["", *why_markdown(summary)]
    return "\n".join(lines) + "\n"


def why_markdown(summary: dict[str, dict[str, float | int | None]]) -> list[str]:
    """The per-trial metrics that explain the ordering: where failed trials stood, how close the gripper got,
    how tilted it was near the box, when it first held the box."""
    lines = [
        "## Why: the per-trial metrics",
        "",
        "Failed trials by the step of the task the operator was in when it ended; closest approach of the gripper "
        "tip to the box centre (median over trials); gripper tilt from pointing straight down while within "
        "6 cm of the box (mean over trials that came that close); time to the first grasp (median over trials "
        "with one); joint steps the safety gate shortened to the velocity limit (mean per trial).",
        "",
        "| Model | Failed in (operator's step) | Closest approach (cm) | Tilt near the box (deg) | "
        "Trials with a grasp | First grasp (s) | Velocity clamps |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, row in summary.items():
        failed = ", ".join(
            f"{key.removeprefix('n_failed_in_phase_')} {row[key]}"
            for key in row
            if key.startswith("n_failed_in_phase_")
        )
        closest = row["median_min_box_distance_m"]
        lines.append(
            f"| {name} | {failed or '-'} | {'-' if closest is None else f'{100 * closest:.1f}'} | "
            f"{_fmt(row['mean_approach_tilt_deg'], '.0f')} | {row['n_with_a_grasp']} / {row['n_trials']} | "
            f"{_fmt(row['median_time_to_first_grasp_s'], '.1f')} | {_fmt(row['mean_velocity_clamps'], '.0f')} |"
        )
    return lines


def write_outputs(out: Path, runs: Sequence[TrialRun], config: dict[str, object], wall_s: float) -> str:
    """``out/results.json`` and ``out/table_iv.md``; returns the Markdown."""
    out.mkdir(parents=True, exist_ok=True)
    document = results_document(runs, config, wall_s)
    (out / "results.json").write_text(json.dumps(document, indent=2, sort_keys=False, default=str) + "\n")
    markdown = table_iv_markdown(runs)
    (out / "table_iv.md").write_text(markdown)
    return markdown
