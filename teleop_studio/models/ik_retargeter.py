"""The prior-work baseline: a linear coordinate transfer of the hand pose, then inverse kinematics.

Transfer (operator frame -> robot base frame), per arm::

    p_rel      = p_hand - p_head                      # head-relative, operator axes (x fwd, y left, z up)
    p_base_goal = scale * R_base_operator @ p_rel + offset

``R_base_operator`` is a fixed yaw (identity by default: the operator stands behind the robot, facing the
same way), ``scale`` is the motion gain. Only the head's *position* is subtracted, not its rotation, so that
looking around does not move the arm. The ``offset`` is the clutch: it is re-solved at every engage
(squeeze pressed) so that the hand's current place maps onto the gripper's current place, so the robot
follows the hand's *displacement since engage* and never jumps on engage. Orientation follows the hand's
rotation since engage, expressed in operator axes and applied to the gripper's engage orientation.
Trigger > 0.5 closes the gripper; the right controller drives the right arm, the left the left.

IK is a few damped-least-squares steps per frame, warm-started from the previous solution, on a numpy
forward kinematics of the serial chain (~0.13 ms per FK + Jacobian, ~9x faster than two torch calls for
one pose, which keeps the input-to-command latency well below 5 ms). ``tests/test_retarget_ik.py`` checks
it against :class:`~teleop_studio.robot.ArmKinematics` to 1e-6.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from teleop_studio.errors import TeleopError
from teleop_studio.geometry import matrix_from_quat_wxyz
from teleop_studio.models.retargeter import Retargeter, RetargetOutput
from teleop_studio.robot.description import ARM_SIDES, ArmSide, BaxterDescription, load_baxter
from teleop_studio.robot.fast_kinematics import SerialChainFk
from teleop_studio.robot.ik import rotation_error
from teleop_studio.types import ArmState, OperatorFrame

_MAX_STEP_RAD = 0.2  # per DLS iteration: far goals are walked to, not jumped to


class IkRetargeterConfigError(TeleopError, ValueError):
    """An IK retargeter setting is out of range."""


@dataclass(frozen=True)
class IkRetargeterConfig:
    scale: float = 1.0  # robot metres per operator metre
    yaw_base_operator_rad: float = 0.0  # fixed rotation of the operator axes into the base frame
    follow_orientation: bool = True
    iterations: int = 4  # DLS steps per frame; with warm starts, 90 Hz input converges within a few frames
    damping: float = 0.05
    rotation_weight: float = 0.5  # metres per radian in the IK error
    squeeze_threshold: float = 0.5
    trigger_threshold: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise IkRetargeterConfigError(f"scale must be a positive finite number, got {self.scale!r}")
        if not 1 <= self.iterations <= 100:
            raise IkRetargeterConfigError(f"iterations must be in 1..100, got {self.iterations!r}")
        if not (math.isfinite(self.damping) and self.damping > 0):
            raise IkRetargeterConfigError(f"damping must be positive, got {self.damping!r}")

    @property
    def R_base_operator(self) -> np.ndarray:
        c, s = math.cos(self.yaw_base_operator_rad), math.sin(self.yaw_base_operator_rad)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass
class _Clutch:
    p_rel_engage: np.ndarray  # (3,) hand minus head, operator frame
    R_hand_engage: np.ndarray  # (3, 3) operator frame
    T_base_ee_engage: np.ndarray  # (4, 4)
    q_solution: np.ndarray  # (7,) warm start for the next frame


class IkRetargeter(Retargeter):
    """Linear coordinate transfer + DLS inverse kinematics with a squeeze clutch (see the module docstring)."""

    name = "ik"

    def __init__(self, config: IkRetargeterConfig | None = None, description: BaxterDescription | None = None):
        self.config = config or IkRetargeterConfig()
        description = description or load_baxter()
        self.specs = {side: description.arm(side) for side in ARM_SIDES}
        self.fk = {side: SerialChainFk(description, self.specs[side]) for side in ARM_SIDES}
        self._clutch: dict[ArmSide, _Clutch] = {}

    def reset(self, side: ArmSide | None = None) -> None:
        for s in ARM_SIDES if side is None else (side,):
            self._clutch.pop(s, None)

    def engaged(self, side: ArmSide) -> bool:
        return side in self._clutch

    def _retarget(self, frame: OperatorFrame, side: ArmSide, arm: ArmState) -> RetargetOutput:
        ctrl = getattr(frame, side)
        spec = self.specs[side]
        gripper = bool(ctrl.trigger > self.config.trigger_threshold)
        q_now = np.clip(np.asarray(arm.q_rad, dtype=np.float64), spec.lower_rad, spec.upper_rad)  # (7,)
        if not ctrl.squeeze > self.config.squeeze_threshold:
            self._clutch.pop(side, None)
            return RetargetOutput(side, q_now, gripper)
        p_rel = np.asarray(ctrl.grip.position_m, dtype=np.float64) - np.asarray(frame.head.position_m)  # (3,)
        R_hand = matrix_from_quat_wxyz(ctrl.grip.quat_wxyz)  # (3, 3)
        clutch = self._clutch.get(side)
        if clutch is None:
            T_engage, _ = self.fk[side].forward_and_jacobian(q_now)
            clutch = self._clutch[side] = _Clutch(p_rel, R_hand, T_engage, q_now)
        T_goal = self._goal(clutch, p_rel, R_hand)
        clutch.q_solution = self._solve(side, T_goal, clutch.q_solution)
        return RetargetOutput(side, clutch.q_solution.copy(), gripper, T_goal)

    def _goal(self, clutch: _Clutch, p_rel: np.ndarray, R_hand: np.ndarray) -> np.ndarray:
        R = self.config.R_base_operator
        T_goal = clutch.T_base_ee_engage.copy()
        T_goal[:3, 3] += self.config.scale * R @ (p_rel - clutch.p_rel_engage)
        if self.config.follow_orientation:
            R_delta_op = R_hand @ clutch.R_hand_engage.T  # rotation since engage, operator axes
            T_goal[:3, :3] = R @ R_delta_op @ R.T @ clutch.T_base_ee_engage[:3, :3]
        return T_goal

    def _solve(self, side: ArmSide, T_goal: np.ndarray, q_seed: np.ndarray) -> np.ndarray:
        spec, fk, cfg = self.specs[side], self.fk[side], self.config
        w = np.array([1.0, 1.0, 1.0, cfg.rotation_weight, cfg.rotation_weight, cfg.rotation_weight])
        q = q_seed.copy()
        for _ in range(cfg.iterations):
            T, J = fk.forward_and_jacobian(q)
            e = np.concatenate([T_goal[:3, 3] - T[:3, 3], rotation_error(T[:3, :3], T_goal[:3, :3])]) * w  # (6,)
            if np.linalg.norm(e) < 1e-5:
                break
            Jw = J * w[:, None]  # (6, 7)
            dq = Jw.T @ np.linalg.solve(Jw @ Jw.T + cfg.damping**2 * np.eye(6), e)  # (7,)
            biggest = float(np.abs(dq).max())
            if biggest > _MAX_STEP_RAD:
                dq *= _MAX_STEP_RAD / biggest
            q = np.clip(q + dq, spec.lower_rad, spec.upper_rad)
        return q
