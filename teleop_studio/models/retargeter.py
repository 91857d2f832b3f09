"""The one interface from operator motion to joint targets, shared by IK, learned and RL retargeters.

A retargeter *proposes*; the safety gate decides. So the output is a :class:`RetargetOutput`, not an
``ArmCommand``: nothing a retargeter returns can reach the robot without being clamped. Learned models
(the correspondence MLP, the scikit-learn baselines) will add ``fit``/``predict``/``save``/``load`` on their
own subclasses; the base only fixes the per-frame call the control loop makes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from teleop_studio.errors import TeleopError
from teleop_studio.robot.description import ARM_SIDES, ArmSide
from teleop_studio.types import ArmState, OperatorFrame


class RetargetError(TeleopError):
    """A retargeter was asked for something it cannot do (an unknown name, a missing controller)."""


@dataclass(frozen=True)
class RetargetOutput:
    """A retargeter's proposal for one arm, before the safety gate."""

    side: ArmSide
    q_target_rad: np.ndarray  # (7,) ArmSpec.joint_names order
    gripper_closed: bool
    T_base_goal: np.ndarray | None = None  # (4, 4) the tip pose aimed at, for the console's ghost gripper


class Retargeter(ABC):
    """Maps one operator frame to one arm's joint targets; may keep state across frames (a clutch)."""

    name: str = "retargeter"

    def reset(self, side: ArmSide | None = None) -> None:  # noqa: B027 - stateless retargeters need nothing
        """Forget per-arm state (clutch anchors, filters); the loop calls it whenever the gate holds an arm,
        so motion always resumes from where the robot is."""

    def inputs_needed(self, side: ArmSide) -> tuple[str, ...]:
        """The tracked devices the ``side`` arm's mapping reads; the safety gate holds the arm unless every one
        is present and plausible. Most maps read the head and that arm's controller."""
        return ("head", side)

    def retarget(self, frame: OperatorFrame, side: ArmSide, arm: ArmState) -> RetargetOutput:
        """Checked entry point: the arm must have input in ``frame``; the output is shape-asserted."""
        if side not in ARM_SIDES:
            raise RetargetError(f"unknown arm {side!r}; choose one of {list(ARM_SIDES)}")
        if getattr(frame, side) is None:
            raise RetargetError(f"frame {frame.sequence} has no {side} controller; the gate should have held the arm")
        out = self._retarget(frame, side, arm)
        assert out.side == side, (out.side, side)
        assert np.shape(out.q_target_rad) == (7,), np.shape(out.q_target_rad)
        return out

    @abstractmethod
    def _retarget(self, frame: OperatorFrame, side: ArmSide, arm: ArmState) -> RetargetOutput:
        """The mapping itself; ``arm`` is the measured state of the arm being driven."""
