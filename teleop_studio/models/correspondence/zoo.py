"""Every correspondence model kind by name, in the seed's table order, and the shipped default files."""

from __future__ import annotations

from pathlib import Path

from teleop_studio.models.correspondence.deep import DeepRegressor
from teleop_studio.models.correspondence.regressor import ArmRegressor, ModelError, model_filename
from teleop_studio.models.correspondence.sklearn_models import SKLEARN_LABELS, SklearnRegressor

MODEL_KINDS: tuple[str, ...] = (*SKLEARN_LABELS, "deep")
MODEL_LABELS: dict[str, str] = {**SKLEARN_LABELS, "deep": DeepRegressor.label}
DEFAULT_MODEL_DIR = Path(__file__).resolve().parent.parent / "defaults"


def make_regressor(kind: str, side: str, seed: int = 0) -> ArmRegressor:
    """An unfitted model of ``kind`` for the ``side`` arm."""
    if kind == "deep":
        return DeepRegressor(side, seed)
    if kind in SKLEARN_LABELS:
        return SklearnRegressor(kind, side, seed)
    raise ModelError(f"unknown correspondence model {kind!r}; choose one of {list(MODEL_KINDS)}")


def model_path(kind: str, side: str, model_dir: Path) -> Path:
    return Path(model_dir) / model_filename(kind, side)
