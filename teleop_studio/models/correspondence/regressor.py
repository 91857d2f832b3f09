"""One interface for every learned correspondence model of one arm: fit, predict one frame, predict a batch,
save, load. Inputs are standardized with statistics kept in the model (and so in its file), because a
model without them silently mis-predicts on the live stream.

Concrete kinds live in ``sklearn_models`` (linear, kernel ridge, SVR) and ``deep`` (the seed's network);
``load_regressor`` reads any of their files back.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import ClassVar

import numpy as np

from teleop_studio.errors import TeleopError
from teleop_studio.models.correspondence.features import N_FEATURES

N_JOINTS = 7
MIN_TRAIN_SAMPLES = 50


class ModelError(TeleopError, ValueError):
    """A correspondence model was given bad data, used before fitting, or its file cannot be read."""


@dataclass(frozen=True)
class Standardizer:
    """Per-column mean and scale; a constant column keeps scale 1 so it maps to 0 instead of NaN."""

    mean: np.ndarray  # (D,)
    scale: np.ndarray  # (D,)

    @classmethod
    def fit(cls, values: np.ndarray) -> Standardizer:
        std = values.std(axis=0)
        return cls(values.mean(axis=0), np.where(std > 1e-12, std, 1.0))

    def forward(self, values: np.ndarray) -> np.ndarray:
        return (values - self.mean) / self.scale

    def inverse(self, values: np.ndarray) -> np.ndarray:
        return values * self.scale + self.mean

    def to_dict(self) -> dict[str, list[float]]:
        return {"mean": self.mean.tolist(), "scale": self.scale.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> Standardizer:
        return cls(np.asarray(d["mean"], dtype=np.float64), np.asarray(d["scale"], dtype=np.float64))


@dataclass(frozen=True)
class FitInfo:
    """What a fit saw and did, kept with the model so a table can say it."""

    n_samples: int  # rows given to fit
    n_used: int  # rows actually used (kernel models subsample)
    fit_s: float
    epochs: int = 0  # deep network only
    converged: bool = True  # deep network: the loss stopped changing before the epoch cap
    final_loss: float = math.nan  # deep network: training MSE in rad^2
    extra: dict[str, float] = field(default_factory=dict)


def check_training_data(inputs: np.ndarray, targets_rad: np.ndarray, who: str) -> None:
    """Shapes, finiteness and size; the message names the problem so no silent model is ever made."""
    inputs, targets_rad = np.asarray(inputs), np.asarray(targets_rad)
    if inputs.ndim != 2 or inputs.shape[1] != N_FEATURES:
        raise ModelError(f"{who}: inputs have shape {inputs.shape}, expected (N, {N_FEATURES})")
    if targets_rad.ndim != 2 or targets_rad.shape != (len(inputs), N_JOINTS):
        raise ModelError(f"{who}: targets have shape {targets_rad.shape}, expected ({len(inputs)}, {N_JOINTS})")
    if len(inputs) < MIN_TRAIN_SAMPLES:
        raise ModelError(f"{who}: only {len(inputs)} training samples; record at least {MIN_TRAIN_SAMPLES}")
    for name, values in (("inputs", inputs), ("targets", targets_rad)):
        bad = ~np.isfinite(values).all(axis=1)
        if bad.any():
            raise ModelError(
                f"{who}: {int(bad.sum())} {name} rows are non-finite (first at row {int(np.argmax(bad))}); "
                "clean the data before fitting"
            )


class ArmRegressor(ABC):
    """Controllers (14 inputs) -> one arm's 7 joint angles in radians (ArmSpec.joint_names order)."""

    kind: ClassVar[str]
    label: ClassVar[str]  # the seed's table row name

    def __init__(self, side: str, seed: int = 0):
        if side not in ("left", "right"):
            raise ModelError(f"unknown arm {side!r}; choose 'left' or 'right'")
        self.side = side
        self.seed = seed
        self.x_std: Standardizer | None = None
        self.fit_info: FitInfo | None = None

    @property
    def fitted(self) -> bool:
        return self.x_std is not None

    def fit(self, inputs: np.ndarray, targets_rad: np.ndarray, progress: bool = False) -> ArmRegressor:
        """Fit on (N, 14) inputs and (N, 7) targets; returns self."""
        check_training_data(inputs, targets_rad, f"{self.kind} ({self.side} arm)")
        start = time.perf_counter()
        self.x_std = Standardizer.fit(np.asarray(inputs, dtype=np.float64))
        info = self._fit(self.x_std.forward(np.asarray(inputs, dtype=np.float64)), np.asarray(targets_rad), progress)
        self.fit_info = replace(info, n_samples=len(inputs), fit_s=time.perf_counter() - start)
        return self

    def predict(self, x: np.ndarray) -> np.ndarray:
        """One (14,) input -> (7,) joints; the per-frame path the control loop calls."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (N_FEATURES,):
            raise ModelError(f"{self.kind}: one input must have shape ({N_FEATURES},), got {x.shape}")
        if not np.isfinite(x).all():
            raise ModelError(f"{self.kind}: the input has non-finite values; the gate should have held the arm")
        return self._predict_one(self._standardizer().forward(x))

    def predict_batch(self, inputs: np.ndarray) -> np.ndarray:
        """(N, 14) -> (N, 7)."""
        inputs = np.asarray(inputs, dtype=np.float64)
        if inputs.ndim != 2 or inputs.shape[1] != N_FEATURES:
            raise ModelError(f"{self.kind}: a batch must have shape (N, {N_FEATURES}), got {inputs.shape}")
        if not np.isfinite(inputs).all():
            raise ModelError(f"{self.kind}: the batch has non-finite values")
        out = self._predict_batch(self._standardizer().forward(inputs))
        assert out.shape == (len(inputs), N_JOINTS), out.shape
        return out

    def _standardizer(self) -> Standardizer:
        if self.x_std is None:
            raise ModelError(f"{self.kind} ({self.side} arm) is not fitted; call fit() or load a model file")
        return self.x_std

    def save(self, path: Path) -> Path:
        """Write the model (weights, standardizer, fit info) to ``path``; the suffix is the kind's own."""
        self._standardizer()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self._save(path)
        return path

    @abstractmethod
    def _fit(self, x_std: np.ndarray, targets_rad: np.ndarray, progress: bool) -> FitInfo: ...

    @abstractmethod
    def _predict_one(self, x_std: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _predict_batch(self, x_std: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _save(self, path: Path) -> None: ...


def model_filename(kind: str, side: str) -> str:
    """The file name a model of ``kind`` for ``side`` is saved under in a model directory."""
    suffix = ".pt" if kind == "deep" else ".joblib"
    return f"{kind}_{side}{suffix}"


def load_regressor(path: Path) -> ArmRegressor:
    """Any saved correspondence model, by its suffix (.pt: deep network, .joblib: scikit-learn)."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"no model file at {path}; build the defaults with `python scripts/build_default_models.py`")
    if path.suffix == ".pt":
        from teleop_studio.models.correspondence.deep import DeepRegressor

        return DeepRegressor.load(path)
    if path.suffix == ".joblib":
        from teleop_studio.models.correspondence.sklearn_models import SklearnRegressor

        return SklearnRegressor.load(path)
    raise ModelError(f"{path}: unknown model file type {path.suffix!r}; expected .pt or .joblib")
