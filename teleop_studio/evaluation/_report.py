"""Scores -> ``results.json`` (flat keys, units in names) and the Markdown tables, our numbers beside the seed's."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from teleop_studio.evaluation._metrics import QUAT_COMPONENTS
from teleop_studio.evaluation._scores import ArmScores, KindScores
from teleop_studio.evaluation._seed import SEED_COSINES, SEED_EE_DISTANCE_M, SEED_RMSE_RAD, seed_results

NON_KERNEL = ("linear", "deep")


@dataclass(frozen=True)
class RunInfo:
    data_dir: Path
    sessions: int
    synthetic_sessions: int
    held_out: str
    cv_demonstrators: dict[str, tuple[str, ...]]  # arm -> names
    n_samples: dict[str, int]  # arm -> rows over every demonstrator
    kinds: tuple[str, ...]
    labels: dict[str, str]
    workers: int
    seed: int
    deep_max_epochs: int
    trajectory_poses: int
    cpu_count: int
    evaluation_s: float

    @property
    def synthetic(self) -> bool:
        return self.synthetic_sessions > 0


def _kernel_kinds(kinds: Sequence[str]) -> list[str]:
    return [k for k in kinds if k not in NON_KERNEL]


def kernel_train_samples(arms: Sequence[ArmScores]) -> int | None:
    used = [s.n_used_max for a in arms for k, s in a.kinds.items() if k not in NON_KERNEL]
    return max(used) if used else None


def _kind_results(prefix: str, s: KindScores) -> dict[str, Any]:
    out: dict[str, Any] = {
        f"{prefix}_rmse_rad": s.rmse_rad,
        f"{prefix}_rmse_std_rad": s.rmse_std_rad,
        f"{prefix}_fold_rmse_rad": list(s.fold_rmse_rad),
        f"{prefix}_heldout_rmse_rad": s.trajectory_rmse_rad,
        f"{prefix}_ee_distance_m": s.ee_distance_m,
        **{f"{prefix}_cosine_q{c}": s.cosines[c] for c in QUAT_COMPONENTS},
        f"{prefix}_train_samples_used": s.n_used_max,
        f"{prefix}_fit_s": s.fit_s_total,
    }
    if s.kind == "deep":
        out |= {
            f"{prefix}_epochs": s.final_epochs,
            f"{prefix}_converged": s.final_converged,
            f"{prefix}_final_loss_rad2": s.final_loss,
            f"{prefix}_fold_epochs": list(s.fold_epochs),
            f"{prefix}_fold_converged": list(s.fold_converged),
            f"{prefix}_fits_converged": sum(s.fold_converged) + int(s.final_converged),
        }
    return out


def results_dict(run: RunInfo, arms: Sequence[ArmScores]) -> dict[str, Any]:
    out: dict[str, Any] = {
        "synthetic": run.synthetic,
        "sessions": run.sessions,
        "synthetic_sessions": run.synthetic_sessions,
        "data_dir": str(run.data_dir),
        "held_out": run.held_out,
        "n_folds": min(len(names) for names in run.cv_demonstrators.values()),
        "arms": [a.side for a in arms],
        "kinds": list(run.kinds),
        "kernel_train_samples": kernel_train_samples(arms),
        "deep_max_epochs": run.deep_max_epochs,
        "trajectory_poses_requested": run.trajectory_poses,
        "seed": run.seed,
        "workers": run.workers,
        "cpu_count": run.cpu_count,
        "evaluation_s": run.evaluation_s,
    }
    for arm in arms:
        side = arm.side
        out[f"{side}_n_folds"] = len(run.cv_demonstrators[side])
        out[f"{side}_cv_demonstrators"] = list(run.cv_demonstrators[side])
        out[f"{side}_n_samples"] = run.n_samples[side]
        out[f"{side}_fold_test_samples"] = list(arm.fold_sizes)
        out[f"{side}_trajectory_poses"] = arm.trajectory_poses
        for kind, scores in arm.kinds.items():
            out |= _kind_results(f"{kind}_{side}", scores)
        t, p = arm.significance, f"linear_vs_poly2_{side}"
        out |= {
            f"{p}_test": "wilcoxon signed-rank, per-sample joint RMS error over all CV folds",
            f"{p}_n_samples": t.n_samples,
            f"{p}_statistic": t.statistic,
            f"{p}_p_value": t.p_value,
            f"{p}_linear_mean_error_rad": t.linear_mean_error_rad,
            f"{p}_poly2_mean_error_rad": t.poly2_mean_error_rad,
            f"{p}_fold_n": t.n_folds,
            f"{p}_fold_statistic": t.fold_statistic,
            f"{p}_fold_p_value": t.fold_p_value,
        }
    return out | seed_results()


def json_safe(value: Any) -> Any:
    """NaN and infinity become null: strict JSON has no spelling for them."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, list):
        return [json_safe(v) for v in value]
    return value


# -- Markdown ---------------------------------------------------------------------------------------------------


def _f(value: float | None, digits: int = 4) -> str:
    return "—" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _p(value: float) -> str:
    if not math.isfinite(value):
        return "—"
    return "< 1e-300 (underflow)" if value == 0.0 else f"{value:.3g}"


def header(run: RunInfo, arms: Sequence[ArmScores]) -> str:
    if run.synthetic:
        data = (
            f"Data: SYNTHETIC ({run.synthetic_sessions} of {run.sessions} sessions in `{run.data_dir}` come from "
            "`teleop-studio synth correspondence`; these are results on that generator, not on the seed's recordings)"
        )
    else:
        data = f"Data: recorded ({run.sessions} sessions in `{run.data_dir}`, none marked synthetic)"
    lines = [data, ""]
    for arm in arms:
        names = run.cv_demonstrators[arm.side]
        lines.append(
            f"- {arm.side} arm: {run.n_samples[arm.side]} samples; leave-one-demonstrator-out over {len(names)} "
            f"demonstrators (train on {len(names) - 1}, test on 1, mean over folds)"
        )
    kernel = _kernel_kinds(run.kinds)
    if kernel:
        rows = [a.kinds[k].n_samples_min for a in arms for k in kernel]
        lines.append(
            f"- kernel models ({', '.join(kernel)}) train on at most {kernel_train_samples(arms)} rows per fit, a "
            f"seeded random subsample of the fit's training rows (at least {min(rows)} per fit here); linear "
            "regression and the deep network use every row"
        )
    if "deep" in run.kinds:
        fits = [a.kinds["deep"] for a in arms]
        done = sum(sum(s.fold_converged) + s.final_converged for s in fits)
        total = sum(len(s.fold_converged) + 1 for s in fits)
        lines.append(
            f"- deep network: at most {run.deep_max_epochs} epochs; met the seed's stopping rule (training loss "
            f"change < 1e-4 over 10 epochs) in {done} of {total} fits"
        )
    lines.append(f"- held out for the offline experiment: {run.held_out}")
    return "\n".join(lines) + "\n"


def table_i(run: RunInfo, arms: Sequence[ArmScores]) -> str:
    cols = " | ".join(f"{a.side.title()} ours (rad) | {a.side.title()} seed" for a in arms)
    lines = [
        "## Table I: test RMSE of controller -> Baxter joint models (leave-one-demonstrator-out, radians)",
        "",
        "Ours: mean ± standard deviation over folds.",
        "",
        f"| Model | {cols} |",
        "|---|" + "---:|" * (2 * len(arms)),
    ]
    for kind in run.kinds:
        cells = []
        for arm in arms:
            s = arm.kinds[kind]
            cells += [f"{s.rmse_rad:.4f} ± {s.rmse_std_rad:.4f}", _f(SEED_RMSE_RAD.get(kind, {}).get(arm.side))]
        lines.append(f"| {run.labels[kind]} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def table_ii(run: RunInfo, arms: Sequence[ArmScores]) -> str:
    cols = " | ".join(f"{a.side.title()} ours (m)" for a in arms)
    lines = [
        "## Table II: mean Euclidean distance between the end effector under predicted and true joints (FK)",
        "",
        f"Final models (trained on every cross-validation demonstrator) on {run.held_out}'s first "
        f"{'/'.join(str(a.trajectory_poses) for a in arms)} poses ({'/'.join(a.side for a in arms)}). "
        "The seed does not say which arm its number is for.",
        "",
        f"| Model | {cols} | Seed (m) |",
        "|---|" + "---:|" * (len(arms) + 1),
    ]
    for kind in run.kinds:
        cells = [_f(arm.kinds[kind].ee_distance_m) for arm in arms] + [_f(SEED_EE_DISTANCE_M.get(kind))]
        lines.append(f"| {run.labels[kind]} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def table_iii(run: RunInfo, arms: Sequence[ArmScores]) -> str:
    comps = " | ".join(f"{c}_r" for c in QUAT_COMPONENTS)
    seed_comps = " | ".join(f"seed {c}_r" for c in QUAT_COMPONENTS)
    lines = [
        "## Table III: cosine similarity over time of each end-effector quaternion component, predicted vs true",
        "",
        "Same trajectory as Table II; each predicted quaternion is put on the truth's sign first (q and -q are "
        "one rotation). The seed does not say which arm its numbers are for.",
    ]
    for arm in arms:
        lines += ["", f"### {arm.side.title()} arm", "", f"| Model | {comps} | {seed_comps} |", "|---|" + "---:|" * 8]
        for kind in run.kinds:
            ours = [_f(arm.kinds[kind].cosines[c], 3) for c in QUAT_COMPONENTS]
            seed = [_f(SEED_COSINES.get(kind, {}).get(c), 3) for c in QUAT_COMPONENTS]
            lines.append(f"| {run.labels[kind]} | " + " | ".join(ours + seed) + " |")
    return "\n".join(lines) + "\n"


def significance(run: RunInfo, arms: Sequence[ArmScores]) -> str:
    lines = [
        "## Linear regression without vs with degree-2 polynomial features (the seed's non-linearity test)",
        "",
        "Both fitted on every fold's training demonstrators (all rows); paired Wilcoxon signed-rank test on each "
        "test sample's RMS joint error, pooled over the folds. The seed reports p < 1e-16 (polynomial better).",
        "",
        "| Arm | Samples | Linear mean error (rad) | Poly-2 mean error (rad) | Lower error | Wilcoxon W | p-value | "
        "Per-fold p (demonstrators) |",
        "|---|---:|---:|---:|---|---:|---:|---:|",
    ]
    for arm in arms:
        t = arm.significance
        lower = "poly-2" if t.poly2_mean_error_rad < t.linear_mean_error_rad else "linear"
        lines.append(
            f"| {arm.side} | {t.n_samples} | {t.linear_mean_error_rad:.4f} | {t.poly2_mean_error_rad:.4f} | {lower} | "
            f"{_f(t.statistic, 1)} | {_p(t.p_value)} | {_p(t.fold_p_value)} (n={t.n_folds}) |"
        )
    lines += [
        "",
        "Samples 25 ms apart are strongly autocorrelated, so the per-sample p-value overstates the evidence; the "
        "per-fold test pairs the two models' fold RMSEs (one value per held-out demonstrator), and with n folds "
        "its smallest possible two-sided p is 2 / 2^n.",
    ]
    return "\n".join(lines) + "\n"


def write_tables(out_dir: Path, run: RunInfo, arms: Sequence[ArmScores]) -> str:
    """Write ``table_i.md`` ... ``significance.md`` and ``tables.md`` (all of them); return the latter's text."""
    head = header(run, arms)
    parts = {
        "table_i.md": table_i(run, arms),
        "table_ii.md": table_ii(run, arms),
        "table_iii.md": table_iii(run, arms),
        "significance.md": significance(run, arms),
    }
    for name, body in parts.items():
        (out_dir / name).write_text(f"{head}\n{body}")
    everything = head + "".join(f"\n{body}" for body in parts.values())
    (out_dir / "tables.md").write_text(everything)
    return everything
