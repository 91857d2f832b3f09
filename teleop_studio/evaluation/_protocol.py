"""The seed's protocol (Sec. IV-C, IV-F): hold one demonstrator out; leave-one-demonstrator-out cross-validation
over the others (train on all but one, test on that one, average); then train on every cross-validation
demonstrator and predict the held-out person's first poses (the offline experiment).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teleop_studio.data.dataset import DatasetError, DemonstratorArrays, leave_one_out
from teleop_studio.evaluation._folds import FINAL_FOLD, POLY2_LINEAR, FitOutcome, FitTask

MIN_DEMONSTRATORS = 3  # one held out, and at least two so cross-validation can train on one and test on another
SKLEARN_FIRST = ("svr-poly3", "svr-poly2", "svr-rbf", "krr-poly2", "krr-rbf", "linear", POLY2_LINEAR)


@dataclass(frozen=True)
class DataSummary:
    sessions: int
    synthetic_sessions: int

    @property
    def synthetic(self) -> bool:
        return self.synthetic_sessions > 0


def read_data_summary(directory: Path) -> DataSummary:
    """How many sessions the directory holds and how many of them are synthetic (their metadata says so)."""
    from teleop_studio.data.reading import DemoReader

    paths = sorted(Path(directory).glob("*.mcap"))
    synthetic = 0
    for path in paths:
        with DemoReader(path) as reader:
            synthetic += reader.metadata().params.get("synthetic") == "true"
    return DataSummary(sessions=len(paths), synthetic_sessions=synthetic)


def load_side(job: tuple[Path, str]) -> list[DemonstratorArrays]:
    """One arm's sessions of a directory (a pool task: reading ~20 MCAP files takes ~15 s per arm)."""
    from teleop_studio.data.synthetic_mcap import load_mcap_directory

    directory, side = job
    return load_mcap_directory(directory, side)


def check_demonstrators(side: str, demonstrators: Sequence[DemonstratorArrays], directory: Path) -> None:
    names = [d.name for d in demonstrators]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise DatasetError(
            f"{directory}: the {side} arm has more than one session for {duplicates}; cross-validation holds out "
            "whole demonstrators, so keep one session per demonstrator and arm (or give them distinct operator ids)"
        )
    if len(demonstrators) < MIN_DEMONSTRATORS:
        raise DatasetError(
            f"{directory}: {len(demonstrators)} {side}-arm demonstrator(s) ({names}); the protocol needs at least "
            f"{MIN_DEMONSTRATORS} (one held out, two or more for leave-one-demonstrator-out); record or generate "
            "more, e.g. `teleop-studio synth correspondence --out DIR --demonstrators 11`"
        )


def choose_held_out(by_side: dict[str, list[DemonstratorArrays]], requested: str | None) -> str:
    """``requested``, or the last demonstrator by name among those who demonstrated with every arm evaluated."""
    names_by_side = {side: {d.name for d in demos} for side, demos in by_side.items()}
    common = sorted(set.intersection(*names_by_side.values()))
    if requested is None:
        if not common:
            raise DatasetError(f"no demonstrator has sessions for every arm {sorted(by_side)}; name one (--held-out)")
        return common[-1]
    for side, names in names_by_side.items():
        if requested not in names:
            raise DatasetError(f"--held-out {requested!r} has no {side}-arm session; choose one of {sorted(names)}")
    return requested


def cv_demonstrators(demonstrators: Sequence[DemonstratorArrays], held_out: str) -> list[DemonstratorArrays]:
    return sorted((d for d in demonstrators if d.name != held_out), key=lambda d: d.name)


def build_tasks(
    side: str,
    demonstrators: Sequence[DemonstratorArrays],
    held_out: str,
    kinds: Sequence[str],
    trajectory_poses: int,
    seed: int,
    max_epochs: int | None,
) -> list[FitTask]:
    """Every fold's fits and the final fit for one arm; the deep network in tasks of its own."""
    cv = cv_demonstrators(demonstrators, held_out)
    sklearn_kinds = tuple(k for k in SKLEARN_FIRST if k in kinds or k in ("linear", POLY2_LINEAR))
    groups = [g for g in (("deep",) if "deep" in kinds else (), sklearn_kinds) if g]
    tasks = []
    for fold in [d.name for d in cv] + [FINAL_FOLD]:
        if fold == FINAL_FOLD:
            split = leave_one_out(list(cv) + [_by_name(demonstrators, held_out)], held_out)
            test_inputs = split.test_inputs[:trajectory_poses]
        else:
            split = leave_one_out(cv, fold)
            test_inputs = split.test_inputs
        for group in groups:
            tasks.append(
                FitTask(side, fold, group, split.train_inputs, split.train_targets_rad, test_inputs, seed, max_epochs)
            )
    return tasks


def _by_name(demonstrators: Sequence[DemonstratorArrays], name: str) -> DemonstratorArrays:
    return next(d for d in demonstrators if d.name == name)


@dataclass(frozen=True)
class ArmOutcomes:
    """One arm's fits, indexed by kind then fold, with the truths they are scored against."""

    side: str
    held_out: str
    folds: tuple[str, ...]  # cross-validation demonstrators in name order
    fold_truth_rad: dict[str, np.ndarray]  # fold -> (N_fold, 7)
    trajectory_truth_rad: np.ndarray  # (P, 7) the held-out person's first poses
    fits: dict[str, dict[str, FitOutcome]]  # kind -> fold (or FINAL_FOLD) -> outcome

    def fold_outcomes(self, kind: str) -> list[FitOutcome]:
        return [self.fits[kind][fold] for fold in self.folds]

    def final(self, kind: str) -> FitOutcome:
        return self.fits[kind][FINAL_FOLD]


def collect(
    side: str,
    demonstrators: Sequence[DemonstratorArrays],
    held_out: str,
    trajectory_poses: int,
    outcomes: Sequence[FitOutcome],
) -> ArmOutcomes:
    cv = cv_demonstrators(demonstrators, held_out)
    fits: dict[str, dict[str, FitOutcome]] = {}
    for outcome in outcomes:
        if outcome.side == side:
            fits.setdefault(outcome.kind, {})[outcome.fold] = outcome
    return ArmOutcomes(
        side=side,
        held_out=held_out,
        folds=tuple(d.name for d in cv),
        fold_truth_rad={d.name: d.targets_rad for d in cv},
        trajectory_truth_rad=_by_name(demonstrators, held_out).targets_rad[:trajectory_poses],
        fits=fits,
    )
