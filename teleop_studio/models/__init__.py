"""Retargeters: operator frames -> joint-target proposals for the safety gate."""

from teleop_studio.models.ik_retargeter import IkRetargeter, IkRetargeterConfig
from teleop_studio.models.registry import RETARGETERS, make_retargeter
from teleop_studio.models.retargeter import Retargeter, RetargetError, RetargetOutput

__all__ = [
    "RETARGETERS",
    "IkRetargeter",
    "IkRetargeterConfig",
    "RetargetError",
    "RetargetOutput",
    "Retargeter",
    "make_retargeter",
]
