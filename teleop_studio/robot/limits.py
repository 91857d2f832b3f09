"""The robot's own last line of defence: refuse joint targets that are non-finite, mis-shaped or out of limits.

The safety gate clamps operator-derived targets before they get here; this check exists so that no caller,
however buggy, can hand the simulator (or a real arm) a NaN or an out-of-range angle. It never clamps:
silently changing a command would hide the bug that produced it.
"""

from __future__ import annotations

import numpy as np

from teleop_studio.errors import InvalidCommandError
from teleop_studio.robot.description import ArmSpec

LIMIT_TOLERANCE_RAD = 1e-6


def checked_joint_targets(spec: ArmSpec, q_target_rad: np.ndarray) -> np.ndarray:
    """Return ``q_target_rad`` as a (7,) float array, or raise ``InvalidCommandError`` naming the problem."""
    q = np.asarray(q_target_rad, dtype=np.float64)
    if q.shape != (7,):
        raise InvalidCommandError(
            f"{spec.side} arm needs 7 joint targets in {spec.joint_names} order, got shape {q.shape}"
        )
    bad = ~np.isfinite(q)
    if bad.any():
        names = [n for n, b in zip(spec.joint_names, bad) if b]
        raise InvalidCommandError(f"{spec.side} arm targets are not finite for {names}; command refused, arm unchanged")
    low = q < spec.lower_rad - LIMIT_TOLERANCE_RAD
    high = q > spec.upper_rad + LIMIT_TOLERANCE_RAD
    if low.any() or high.any():
        details = [
            f"{n}={v:.4f} outside [{lo:.4f}, {hi:.4f}]"
            for n, v, lo, hi, out in zip(spec.joint_names, q, spec.lower_rad, spec.upper_rad, low | high)
            if out
        ]
        raise InvalidCommandError(
            f"{spec.side} arm targets out of joint limits: {'; '.join(details)}. "
            "Clamp with the safety gate first; command refused, arm unchanged"
        )
    return q.copy()
