"""Correspondence models: operator controllers -> Baxter joints, learned from demonstrations (seed 000)."""

from teleop_studio.models.correspondence.features import FEATURE_NAMES, frame_features
from teleop_studio.models.correspondence.regressor import ArmRegressor, FitInfo, ModelError, load_regressor
from teleop_studio.models.correspondence.retargeter import CorrespondenceRetargeter
from teleop_studio.models.correspondence.zoo import MODEL_KINDS, MODEL_LABELS, make_regressor

__all__ = [
    "FEATURE_NAMES",
    "MODEL_KINDS",
    "MODEL_LABELS",
    "ArmRegressor",
    "CorrespondenceRetargeter",
    "FitInfo",
    "ModelError",
    "frame_features",
    "load_regressor",
    "make_regressor",
]
