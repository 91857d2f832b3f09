"""The console's on-screen handles as an operator: drag a hand target, toggle the deadman and the gripper.

viser runs callbacks in a thread pool, so setters only write under a lock; the control loop reads with
``latest()``. The gizmo is live state rather than a stream: every read is a fresh sample stamped now, so it
never goes stale while the console runs. A fast drag moves the handle further between callbacks than a hand
moves between tracking samples, so the reported pose walks toward the handle by at most ``max_step_m`` /
``max_step_rad`` per read instead of tripping the safety gate's jump check.

Frame: hand poses are in the operator frame (x forward, y left, z up). With the IK retargeter's default
transfer (identity rotation, scale 1) a handle displacement expressed in the robot's base axes is the
gripper displacement, so the console may pass base-frame handle poses unchanged.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

import numpy as np

from teleop_studio.errors import TeleopError
from teleop_studio.geometry import quat_angle_between_rad
from teleop_studio.operators.source import OperatorSource
from teleop_studio.types import ControllerInput, OperatorFrame, Pose

DEFAULT_HEAD = Pose(np.array([0.0, 0.0, 1.6]), np.array([1.0, 0.0, 0.0, 0.0]))
DEFAULT_HANDS = {"left": np.array([0.35, 0.25, 1.15]), "right": np.array([0.35, -0.25, 1.15])}


class GizmoError(TeleopError, ValueError):
    """A handle callback passed something that is not a pose."""


def _toward(current: Pose, target: Pose, max_step_m: float, max_step_rad: float) -> Pose:
    delta = target.position_m - current.position_m  # (3,)
    dist = float(np.linalg.norm(delta))
    position = current.position_m + (delta * (max_step_m / dist) if dist > max_step_m else delta)
    angle = float(quat_angle_between_rad(current.quat_wxyz, target.quat_wxyz))
    q_target = target.quat_wxyz if np.dot(current.quat_wxyz, target.quat_wxyz) >= 0 else -target.quat_wxyz
    if angle > max_step_rad:  # normalized lerp: close enough to slerp for steps of a few degrees
        f = max_step_rad / angle
        quat = (1 - f) * current.quat_wxyz + f * q_target
        quat = quat / np.linalg.norm(quat)
    else:
        quat = q_target
    return Pose(position, quat)


class GizmoSource(OperatorSource):
    """Thread-safe handle state -> OperatorFrames with a fixed head pose."""

    name = "gizmo"

    def __init__(
        self,
        *,
        clock: Callable[[], float] = time.monotonic,
        head: Pose = DEFAULT_HEAD,
        max_step_m: float = 0.02,
        max_step_rad: float = math.radians(15.0),
    ):
        self.clock, self.head = clock, head
        self.max_step_m, self.max_step_rad = max_step_m, max_step_rad
        self._lock = threading.Lock()
        identity = np.array([1.0, 0.0, 0.0, 0.0])
        self._target = {s: Pose(p.copy(), identity.copy()) for s, p in DEFAULT_HANDS.items()}
        self._reported = dict(self._target)
        self._deadman = {"left": False, "right": False}
        self._gripper = {"left": False, "right": False}
        self._sequence = 0

    def set_hand_target(self, side: str, position_m: np.ndarray, quat_wxyz: np.ndarray) -> None:
        p, q = np.asarray(position_m, dtype=np.float64), np.asarray(quat_wxyz, dtype=np.float64)
        if side not in self._target or p.shape != (3,) or q.shape != (4,):
            raise GizmoError(
                f"hand target needs side 'left'/'right', (3,) metres and (4,) wxyz; got {side!r}, {p.shape}, {q.shape}"
            )
        if not (np.isfinite(p).all() and np.isfinite(q).all()) or np.linalg.norm(q) < 1e-6:
            raise GizmoError(f"{side} handle pose is not finite or has a zero quaternion; ignoring it")
        with self._lock:
            self._target[side] = Pose(p, q / np.linalg.norm(q))

    def set_deadman(self, side: str, held: bool) -> None:
        with self._lock:
            self._deadman[side] = bool(held)

    def set_gripper(self, side: str, closed: bool) -> None:
        with self._lock:
            self._gripper[side] = bool(closed)

    def latest(self) -> OperatorFrame:
        with self._lock:
            hands = {}
            for side in ("left", "right"):
                # Walk toward the handle only while the deadman is held; otherwise report the handle itself, so
                # drags made while released (or before the gizmo was the source) never replay as a walk later.
                if self._deadman[side]:
                    pose = _toward(self._reported[side], self._target[side], self.max_step_m, self.max_step_rad)
                else:
                    pose = self._target[side]
                self._reported[side] = pose
                hands[side] = ControllerInput(
                    grip=Pose(pose.position_m.copy(), pose.quat_wxyz.copy()),
                    trigger=1.0 if self._gripper[side] else 0.0,
                    squeeze=1.0 if self._deadman[side] else 0.0,
                )
            self._sequence += 1
            return OperatorFrame(t_s=self.clock(), sequence=self._sequence, source="gizmo", head=self.head, **hands)
