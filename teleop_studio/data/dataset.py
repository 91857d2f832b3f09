"""Per-demonstrator training arrays for the correspondence models, with the paper's preprocessing.

Inputs (14 per sample): left controller position minus headset position (3), left quaternion wxyz (4),
right controller position minus headset position (3), right quaternion wxyz (4). Targets: the 7 joints
of the moved Baxter arm. Cross-validation holds out whole demonstrators, as the paper's LOOCV does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teleop_studio.data.synthetic_correspondence import ArmSession, CorrespondenceData
from teleop_studio.errors import TeleopError
from teleop_studio.models.correspondence.features import FEATURE_NAMES, features_from_poses

INPUT_NAMES: tuple[str, ...] = FEATURE_NAMES
SESSION_FIELDS: tuple[str, ...] = ("t_s", "headset", "left_controller", "right_controller", "q_rad")


class DatasetError(TeleopError, ValueError):
    """Correspondence data is missing, malformed or too small for the requested split."""


@dataclass(frozen=True)
class DemonstratorArrays:
    name: str
    side: str
    inputs: np.ndarray  # (N, 14), INPUT_NAMES order
    targets_rad: np.ndarray  # (N, 7)


@dataclass(frozen=True)
class Split:
    train_inputs: np.ndarray  # (N_train, 14)
    train_targets_rad: np.ndarray  # (N_train, 7)
    test_inputs: np.ndarray  # (N_test, 14)
    test_targets_rad: np.ndarray  # (N_test, 7)
    held_out: str


def preprocess(
    name: str, side: str, headset: np.ndarray, left: np.ndarray, right: np.ndarray, q_rad: np.ndarray
) -> DemonstratorArrays:
    """Raw (T, 7) poses and joints -> headset-relative inputs (T, 14) and targets (T, 7); checks every field."""
    arrays = {"headset": headset, "left_controller": left, "right_controller": right, "q_rad": q_rad}
    n = len(q_rad)
    for field_name, values in arrays.items():
        if values.ndim != 2 or values.shape != (n, 7):
            raise DatasetError(
                f"{name} ({side} arm): {field_name} has shape {values.shape}, expected ({n}, 7) like q_rad; "
                "regenerate or re-export the session"
            )
        bad = ~np.isfinite(values).all(axis=1)
        if bad.any():
            raise DatasetError(
                f"{name} ({side} arm): {field_name} has {int(bad.sum())} non-finite rows (first at sample "
                f"{int(np.argmax(bad))}); drop or interpolate those samples before building the dataset"
            )
    if n == 0:
        raise DatasetError(f"{name} ({side} arm): the session is empty; record at least one sample")
    inputs = features_from_poses(headset, left, right)  # (T, 14), the live path's features exactly
    assert inputs.shape == (n, 14), inputs.shape
    return DemonstratorArrays(name=name, side=side, inputs=inputs, targets_rad=q_rad.astype(np.float64))


def from_session(name: str, session: ArmSession) -> DemonstratorArrays:
    return preprocess(
        name, session.side, session.headset, session.left_controller, session.right_controller, session.q_rad
    )


def from_generated(data: CorrespondenceData, side: str) -> list[DemonstratorArrays]:
    """In-memory generator output -> one DemonstratorArrays per demonstrator for the ``side`` arm."""
    if side not in ("left", "right"):
        raise DatasetError(f"unknown arm {side!r}; choose 'left' or 'right'")
    return [from_session(d.name, d.sessions[side]) for d in data.demonstrators]  # type: ignore[index]


def load_npz(path: Path, side: str) -> DemonstratorArrays:
    """One demonstrator's ``.npz`` (as written by ``save_demonstrator_npz``) -> arrays for ``side``."""
    if not path.is_file():
        raise DatasetError(f"{path} does not exist; generate the data first or fix the path")
    with np.load(path, allow_pickle=False) as npz:
        missing = [f"{side}_{f}" for f in SESSION_FIELDS if f"{side}_{f}" not in npz.files]
        if missing:
            raise DatasetError(
                f"{path.stem}: missing arrays {missing} (has {sorted(npz.files)}); was the {side} arm recorded?"
            )
        raw = {f: npz[f"{side}_{f}"] for f in SESSION_FIELDS}
    return preprocess(path.stem, side, raw["headset"], raw["left_controller"], raw["right_controller"], raw["q_rad"])


def load_npz_directory(directory: Path, side: str) -> list[DemonstratorArrays]:
    paths = sorted(directory.glob("*.npz"))
    if not paths:
        raise DatasetError(f"no .npz files in {directory}; run the generator with a save directory first")
    return [load_npz(p, side) for p in paths]


def leave_one_out(demonstrators: Sequence[DemonstratorArrays], held_out: str) -> Split:
    """Train on every demonstrator but ``held_out``, test on ``held_out``."""
    names = [d.name for d in demonstrators]
    if len(demonstrators) < 2:
        raise DatasetError(
            f"leave-one-demonstrator-out needs at least 2 demonstrators, got {len(demonstrators)} ({names}); "
            "generate or load more"
        )
    if held_out not in names:
        raise DatasetError(f"unknown demonstrator {held_out!r}; choose one of {names}")
    train = [d for d in demonstrators if d.name != held_out]
    test = demonstrators[names.index(held_out)]
    return Split(
        train_inputs=np.concatenate([d.inputs for d in train]),
        train_targets_rad=np.concatenate([d.targets_rad for d in train]),
        test_inputs=test.inputs,
        test_targets_rad=test.targets_rad,
        held_out=held_out,
    )


def leave_one_out_splits(demonstrators: Sequence[DemonstratorArrays]) -> list[Split]:
    """One split per demonstrator, in order."""
    return [leave_one_out(demonstrators, d.name) for d in demonstrators]
