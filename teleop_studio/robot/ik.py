"""Damped-least-squares inverse kinematics on the pytorch-kinematics Jacobian, within joint limits.

Warm-started from the current joints, a few iterations suffice for teleoperation steps; from far away,
more iterations converge. Limits are enforced by clamping after every step, so the answer is always
a valid command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from teleop_studio.robot.kinematics import ArmKinematics

_MAX_STEP_RAD = 0.2


@dataclass(frozen=True)
class IkResult:
    q_rad: np.ndarray  # (7,)
    position_error_m: float
    rotation_error_rad: float
    iterations: int


def rotation_error(R_now: np.ndarray, R_goal: np.ndarray) -> np.ndarray:
    """Axis-angle vector (3,) rotating R_now onto R_goal, in the base frame (both IK solvers use this)."""
    R_err = R_goal @ R_now.T
    angle = math.acos(max(-1.0, min(1.0, (float(np.trace(R_err)) - 1.0) / 2.0)))
    axis = np.array([R_err[2, 1] - R_err[1, 2], R_err[0, 2] - R_err[2, 0], R_err[1, 0] - R_err[0, 1]])
    s = float(np.linalg.norm(axis))
    if s > 1e-9:
        return axis / s * angle
    if angle < 1e-6:
        return np.zeros(3)
    # ~180 degrees: the skew part vanishes, but R_err = 2 a a^T - I, so the axis is a column of (R_err + I) / 2.
    M = (R_err + np.eye(3)) / 2.0
    i = int(np.argmax(np.diag(M)))
    a = M[:, i] / math.sqrt(max(M[i, i], 1e-12))
    return a / np.linalg.norm(a) * angle


def solve_ik(
    kin: ArmKinematics,
    T_base_goal: np.ndarray,
    q_seed_rad: np.ndarray,
    *,
    max_iterations: int = 100,
    damping: float = 0.05,
    rotation_weight: float = 0.5,
    tolerance_m: float = 1e-4,
) -> IkResult:
    """Pose IK for one arm: (4, 4) goal tip pose in the base frame -> joints within limits."""
    assert T_base_goal.shape == (4, 4), T_base_goal.shape
    lo, hi = kin.spec.lower_rad, kin.spec.upper_rad
    q = np.clip(np.asarray(q_seed_rad, dtype=np.float64), lo, hi)
    weights = np.array([1, 1, 1, rotation_weight, rotation_weight, rotation_weight])
    pos_err, rot_err = np.inf, np.inf
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007 - the count is returned
        T = kin.forward(q)
        e = np.concatenate([T_base_goal[:3, 3] - T[:3, 3], rotation_error(T[:3, :3], T_base_goal[:3, :3])])  # (6,)
        pos_err, rot_err = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
        if pos_err < tolerance_m and rot_err < 10 * tolerance_m:
            break
        J = kin.jacobian(q) * weights[:, None]  # (6, 7)
        dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), e * weights)  # (7,)
        step = np.abs(dq).max()
        if step > _MAX_STEP_RAD:  # large errors: walk, don't jump (DLS overshoots far from the goal)
            dq *= _MAX_STEP_RAD / step
        q = np.clip(q + dq, lo, hi)
    return IkResult(q_rad=q, position_error_m=pos_err, rotation_error_rad=rot_err, iterations=it)
