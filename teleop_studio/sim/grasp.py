"""How a teleoperator's grasp holds an object in the simulation.

Friction alone between Baxter's thin electric-gripper fingers and a small box is fragile in pybullet
(the box squirts out or slowly slides), which would make trials measure the simulator, not the operator.
So a grasp is made the way a real closed gripper behaves for a rigid box:

1. The gripper is commanded closed (fingers position-controlled toward each other with a 40 N limit).
2. The object counts as *grasped* once its centre lies between the two finger pads (along the finger axis
   within the open gap, and within ``_PAD_REACH_M`` of the pads' midpoint across it) and at least one
   finger touches it.
3. While grasped, a fixed constraint (``maxForce`` ``_HOLD_FORCE_N``) ties the object to the gripper at
   the relative pose it had at that moment, so it moves with the arm and can still be pushed loose by a
   hard collision.
4. Opening the gripper removes the constraint: the object then falls, lands, or tips over under physics.

A grasp is never made on an open gripper or on an object outside the fingers, so a miss stays a miss.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pybullet_utils.bullet_client import BulletClient

from teleop_studio.robot.description import ArmSide

_PAD_REACH_M = 0.03
_GAP_MARGIN_M = 0.006
_HOLD_FORCE_N = 60.0


@dataclass
class _Hold:
    object_name: str
    constraint_id: int


class GraspAssist:
    """Per-arm grasp bookkeeping for a set of graspable bodies."""

    def __init__(
        self,
        client: BulletClient,
        robot_id: int,
        finger_links: dict[ArmSide, tuple[int, int]],
        ee_links: dict[ArmSide, int],
    ):
        self.client = client
        self.robot_id = robot_id
        self.finger_links = finger_links  # side -> (left finger tip link, right finger tip link)
        self.ee_links = ee_links
        self._holds: dict[ArmSide, _Hold] = {}

    def holding(self, side: ArmSide) -> str | None:
        hold = self._holds.get(side)
        return hold.object_name if hold else None

    def update(self, side: ArmSide, closed_cmd: bool, graspable: dict[str, int]) -> None:
        """Call once per physics step with the gripper command and the graspable bodies by name."""
        if not closed_cmd:
            self.release(side)
            return
        if side in self._holds:
            return
        for name, body in graspable.items():
            if any(h.object_name == name for h in self._holds.values()):
                continue
            if self._between_fingers(side, body) and self._touching(side, body):
                self._attach(side, name, body)
                return

    def release(self, side: ArmSide) -> None:
        hold = self._holds.pop(side, None)
        if hold is not None:
            self.client.removeConstraint(hold.constraint_id)

    def release_all(self) -> None:
        for side in list(self._holds):
            self.release(side)

    def _pad_positions(self, side: ArmSide) -> tuple[np.ndarray, np.ndarray]:
        left, right = self.finger_links[side]
        pl = np.array(self.client.getLinkState(self.robot_id, left, computeForwardKinematics=True)[4])
        pr = np.array(self.client.getLinkState(self.robot_id, right, computeForwardKinematics=True)[4])
        return pl, pr

    def _between_fingers(self, side: ArmSide, body: int) -> bool:
        pl, pr = self._pad_positions(side)
        centre = np.array(self.client.getBasePositionAndOrientation(body)[0])
        mid, axis = (pl + pr) / 2, pr - pl
        half_gap = np.linalg.norm(axis) / 2
        axis = axis / max(2 * half_gap, 1e-9)
        offset = centre - mid
        along = float(offset @ axis)
        across = float(np.linalg.norm(offset - along * axis))
        return bool(abs(along) <= half_gap + _GAP_MARGIN_M and across <= _PAD_REACH_M)

    def _touching(self, side: ArmSide, body: int) -> bool:
        return any(
            self.client.getContactPoints(bodyA=self.robot_id, bodyB=body, linkIndexA=link)
            for link in self.finger_links[side]
        )

    def _attach(self, side: ArmSide, name: str, body: int) -> None:
        ee = self.ee_links[side]
        state = self.client.getLinkState(self.robot_id, ee, computeForwardKinematics=True)
        ee_pos, ee_quat = state[4], state[5]
        obj_pos, obj_quat = self.client.getBasePositionAndOrientation(body)
        inv_pos, inv_quat = self.client.invertTransform(ee_pos, ee_quat)
        rel_pos, rel_quat = self.client.multiplyTransforms(inv_pos, inv_quat, obj_pos, obj_quat)
        # The constraint's child frame is the object's own frame; the parent frame is the object pose
        # expressed in the gripper frame, so attaching does not yank the object.
        cid = self.client.createConstraint(
            self.robot_id,
            ee,
            body,
            -1,
            self.client.JOINT_FIXED,
            [0, 0, 0],
            parentFramePosition=rel_pos,
            childFramePosition=[0, 0, 0],
            parentFrameOrientation=rel_quat,
            childFrameOrientation=[0, 0, 0, 1],
        )
        self.client.changeConstraint(cid, maxForce=_HOLD_FORCE_N)
        self._holds[side] = _Hold(name, cid)
