"""A pair of per-arm correspondence models as a Retargeter the console, the trial runner and the bench use.

The map is absolute, as in the seed: the hands' head-relative poses give the joints directly, with no clutch.
So the first active frame can ask for a far pose; the safety gate walks the arm there at the joint velocity
limits. The trigger closes the gripper (> 0.5), as with the IK retargeter.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from teleop_studio.models.correspondence.features import frame_features
from teleop_studio.models.correspondence.regressor import ArmRegressor, load_regressor
from teleop_studio.models.correspondence.zoo import model_path
from teleop_studio.models.retargeter import Retargeter, RetargetError, RetargetOutput
from teleop_studio.robot.description import ARM_SIDES, ArmSide
from teleop_studio.types import ArmState, OperatorFrame

TRIGGER_THRESHOLD = 0.5


class CorrespondenceRetargeter(Retargeter):
    """Joint targets from one fitted :class:`ArmRegressor` per arm."""

    def __init__(self, models: Mapping[str, ArmRegressor], name: str | None = None):
        for side, model in models.items():
            if model.side != side:
                raise RetargetError(f"the model given for the {side} arm was trained for the {model.side} arm")
            if not model.fitted:
                raise RetargetError(f"the {side}-arm {model.kind} model is not fitted")
        if not models:
            raise RetargetError("a correspondence retargeter needs a model for at least one arm")
        self.models = dict(models)
        kinds = {m.kind for m in models.values()}
        self.name = name or "+".join(sorted(kinds))

    @classmethod
    def from_files(cls, kind: str, model_dir: Path | None = None) -> CorrespondenceRetargeter:
        """Both arms' ``kind`` models from ``model_dir``; without one, the defaults (shipped or built once)."""
        from teleop_studio.models.correspondence.defaults import default_model_file

        paths: dict[str, Path] = {
            side: model_path(kind, side, model_dir) if model_dir else default_model_file(kind, side)
            for side in ARM_SIDES
        }
        models: dict[str, ArmRegressor] = {side: load_regressor(path) for side, path in paths.items()}
        for side, model in models.items():
            if model.kind != kind:
                raise RetargetError(f"{paths[side]} holds a {model.kind} model, not {kind}")
        return cls(models, name=kind)

    def inputs_needed(self, side: ArmSide) -> tuple[str, ...]:
        """Both controllers: the seed's 14 inputs include the other hand."""
        return ("head", "left", "right")

    def _retarget(self, frame: OperatorFrame, side: ArmSide, arm: ArmState) -> RetargetOutput:
        model = self.models.get(side)
        if model is None:
            raise RetargetError(f"{self.name} has no model for the {side} arm; train one or drive the other arm")
        try:
            x = frame_features(frame)
        except ValueError as exc:
            raise RetargetError(str(exc)) from exc
        ctrl = getattr(frame, side)
        return RetargetOutput(side, model.predict(x), bool(ctrl.trigger > TRIGGER_THRESHOLD))
