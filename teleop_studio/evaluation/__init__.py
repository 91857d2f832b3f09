"""Offline evaluation of the correspondence models: the seed's protocol, metrics, tables and figures.

``EvaluateCorrespondenceCommand(data=DIR, out=OUT).run()`` is the whole evaluation (what the CLI runs); the
metrics are re-exported for reuse. Only cheap modules are imported here, so the CLI starts fast.
"""

from teleop_studio.evaluation._errors import EvaluationError
from teleop_studio.evaluation._metrics import (
    QUAT_COMPONENTS,
    align_quat_signs,
    component_cosines,
    continuous_quats,
    end_effector_poses,
    joint_rmse_rad,
    mean_distance_m,
    per_sample_error_rad,
)
from teleop_studio.evaluation.cli import ALL_KINDS, EvaluateCorrespondenceCommand

__all__ = [
    "ALL_KINDS",
    "QUAT_COMPONENTS",
    "EvaluateCorrespondenceCommand",
    "EvaluationError",
    "align_quat_signs",
    "component_cosines",
    "continuous_quats",
    "end_effector_poses",
    "joint_rmse_rad",
    "mean_distance_m",
    "per_sample_error_rad",
]
