"""Fits -> the numbers of Tables I-III, the linear-vs-polynomial test and Figure 4's curves, for one arm."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from teleop_studio.evaluation._folds import POLY2_LINEAR
from teleop_studio.evaluation._metrics import (
    align_quat_signs,
    component_cosines,
    continuous_quats,
    end_effector_poses,
    joint_rmse_rad,
    mean_distance_m,
    per_sample_error_rad,
)
from teleop_studio.evaluation._protocol import ArmOutcomes


@dataclass(frozen=True)
class KindScores:
    kind: str
    fold_rmse_rad: tuple[float, ...]  # Table I's cross-validation folds
    trajectory_rmse_rad: float  # the final model on the held-out trajectory
    ee_distance_m: float  # Table II
    cosines: dict[str, float]  # Table III, keys x, y, z, w
    n_used_max: int  # training rows a fit actually used (kernel models subsample)
    n_samples_min: int
    fit_s_total: float
    fold_epochs: tuple[int, ...]
    fold_converged: tuple[bool, ...]
    final_epochs: int
    final_converged: bool
    final_loss: float

    @property
    def rmse_rad(self) -> float:
        return float(np.mean(self.fold_rmse_rad))

    @property
    def rmse_std_rad(self) -> float:
        return float(np.std(self.fold_rmse_rad))


@dataclass(frozen=True)
class PairedTest:
    """Linear regression without vs with degree-2 polynomial features, paired on the same test samples."""

    n_samples: int
    statistic: float  # Wilcoxon signed-rank W over per-sample errors
    p_value: float
    linear_mean_error_rad: float
    poly2_mean_error_rad: float
    n_folds: int
    fold_statistic: float  # the same test over per-fold RMSEs (independent units: demonstrators)
    fold_p_value: float


@dataclass(frozen=True)
class TrajectoryPaths:
    """Figure 4: end-effector position (P, 3) and quaternion (P, 4) wxyz, truth and each kind (sign-aligned)."""

    truth_position_m: np.ndarray
    truth_quat_wxyz: np.ndarray
    position_m: dict[str, np.ndarray]
    quat_wxyz: dict[str, np.ndarray]


@dataclass(frozen=True)
class ArmScores:
    side: str
    kinds: dict[str, KindScores]  # the evaluated kinds, in table order
    significance: PairedTest
    paths: TrajectoryPaths
    fold_sizes: tuple[int, ...]
    trajectory_poses: int


def _wilcoxon(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    from scipy.stats import wilcoxon

    if len(a) < 2 or np.allclose(a, b, rtol=0.0, atol=0.0):
        return math.nan, math.nan
    result = wilcoxon(a, b)
    return float(result.statistic), float(result.pvalue)


def paired_linear_vs_poly2(arm: ArmOutcomes) -> PairedTest:
    linear: list[np.ndarray] = []
    poly2: list[np.ndarray] = []
    fold_linear: list[float] = []
    fold_poly2: list[float] = []
    for fold in arm.folds:
        truth = arm.fold_truth_rad[fold]
        for kind, per_sample, per_fold in (("linear", linear, fold_linear), (POLY2_LINEAR, poly2, fold_poly2)):
            prediction = arm.fits[kind][fold].predictions_rad
            per_sample.append(per_sample_error_rad(prediction, truth))  # (N_fold,)
            per_fold.append(joint_rmse_rad(prediction, truth))
    linear_errors, poly2_errors = np.concatenate(linear), np.concatenate(poly2)  # (N_cv,) each
    statistic, p_value = _wilcoxon(linear_errors, poly2_errors)
    fold_statistic, fold_p_value = _wilcoxon(np.array(fold_linear), np.array(fold_poly2))
    return PairedTest(
        n_samples=len(linear_errors),
        statistic=statistic,
        p_value=p_value,
        linear_mean_error_rad=float(linear_errors.mean()),
        poly2_mean_error_rad=float(poly2_errors.mean()),
        n_folds=len(arm.folds),
        fold_statistic=fold_statistic,
        fold_p_value=fold_p_value,
    )


def score_arm(arm: ArmOutcomes, kinds: Sequence[str]) -> ArmScores:
    truth_position_m, truth_canonical_wxyz = end_effector_poses(arm.side, arm.trajectory_truth_rad)
    truth_quat_wxyz = continuous_quats(truth_canonical_wxyz)  # (P, 4), starting with w >= 0
    scores: dict[str, KindScores] = {}
    positions: dict[str, np.ndarray] = {}
    quats: dict[str, np.ndarray] = {}
    for kind in kinds:
        folds, final = arm.fold_outcomes(kind), arm.final(kind)
        position_m, quat_wxyz = end_effector_poses(arm.side, final.predictions_rad)
        positions[kind], quats[kind] = position_m, align_quat_signs(quat_wxyz, truth_quat_wxyz)
        fits = [*folds, final]
        scores[kind] = KindScores(
            kind=kind,
            fold_rmse_rad=tuple(joint_rmse_rad(o.predictions_rad, arm.fold_truth_rad[o.fold]) for o in folds),
            trajectory_rmse_rad=joint_rmse_rad(final.predictions_rad, arm.trajectory_truth_rad),
            ee_distance_m=mean_distance_m(position_m, truth_position_m),
            cosines=component_cosines(quat_wxyz, truth_quat_wxyz),
            n_used_max=max(o.n_used for o in fits),
            n_samples_min=min(o.n_samples for o in fits),
            fit_s_total=sum(o.fit_s for o in fits),
            fold_epochs=tuple(o.epochs for o in folds),
            fold_converged=tuple(o.converged for o in folds),
            final_epochs=final.epochs,
            final_converged=final.converged,
            final_loss=final.final_loss,
        )
    return ArmScores(
        side=arm.side,
        kinds=scores,
        significance=paired_linear_vs_poly2(arm),
        paths=TrajectoryPaths(truth_position_m, truth_quat_wxyz, positions, quats),
        fold_sizes=tuple(len(arm.fold_truth_rad[f]) for f in arm.folds),
        trajectory_poses=len(arm.trajectory_truth_rad),
    )
