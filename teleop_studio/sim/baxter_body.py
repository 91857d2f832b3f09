"""Baxter loaded into a pybullet client: joint maps, cheap self-collision, mimic fingers, motors.

Self-collision uses the SRDF's ~400 disabled pairs: without them the zero pose already has 45 contacts
and stepping drops from ~9,500 to ~700 steps/s. pybullet ignores URDF ``<mimic>`` tags, so each gripper's
second finger is servoed every step to follow the first (multiplier -1, as the URDF says).
"""

from __future__ import annotations

import numpy as np
from pybullet_utils.bullet_client import BulletClient

from teleop_studio.robot.description import ARM_SIDES, ArmSide, BaxterDescription
from teleop_studio.robot.limits import checked_joint_targets
from teleop_studio.sim.quiet import quiet_c_output

_POSITION_GAIN = 0.6
_VELOCITY_GAIN = 1.0
_FINGER_FORCE_N = 40.0


class BaxterBody:
    """The simulated robot's joints and motors; it knows nothing of scenes or grasps."""

    def __init__(
        self, client: BulletClient, description: BaxterDescription, base_position_m, self_collision: bool = True
    ):
        self.client = client
        self.description = description
        flags = client.URDF_USE_SELF_COLLISION if self_collision else 0
        with quiet_c_output():  # Baxter's massless dummy links each print an inertia warning
            self.body_id = client.loadURDF(
                str(description.urdf_path), basePosition=list(base_position_m), useFixedBase=True, flags=flags
            )
        n = client.getNumJoints(self.body_id)
        infos = [client.getJointInfo(self.body_id, i) for i in range(n)]
        self.joint_index = {info[1].decode(): info[0] for info in infos}
        self.link_index = {info[12].decode(): info[0] for info in infos}
        self.link_index[description.base_link] = -1
        self.movable_joints = tuple(info[1].decode() for info in infos if info[2] != client.JOINT_FIXED)
        self._arm_joint_ids = {s: [self.joint_index[j] for j in description.arm(s).joint_names] for s in ARM_SIDES}
        self._effort = {s: [infos[i][10] for i in self._arm_joint_ids[s]] for s in ARM_SIDES}
        if self_collision:
            self._disable_srdf_pairs()
        self._tie_mimic_fingers()

    def _disable_srdf_pairs(self) -> None:
        for a, b in self.description.disabled_collision_pairs:
            ia, ib = self.link_index.get(a), self.link_index.get(b)
            if ia is not None and ib is not None:
                self.client.setCollisionFilterPair(self.body_id, self.body_id, ia, ib, enableCollision=0)

    def _tie_mimic_fingers(self) -> None:
        self._finger_ids = {
            s: tuple(self.joint_index[j] for j in self.description.arm(s).finger_joints) for s in ARM_SIDES
        }
        self.follow_mimic_fingers()

    def follow_mimic_fingers(self) -> None:
        """Servo each mimic finger to -1 x its driven finger's *measured* position; call every physics step.

        A JOINT_GEAR constraint does the same but cost ~30 % of the step time in measurement; a stiff
        position servo on the mimic joint keeps the relation to within a fraction of a millimetre.
        """
        for driven, mimic in self._finger_ids.values():
            q_driven = self.client.getJointState(self.body_id, driven)[0]
            self.client.setJointMotorControl2(
                self.body_id,
                mimic,
                self.client.POSITION_CONTROL,
                targetPosition=-q_driven,
                force=_FINGER_FORCE_N,
                positionGain=1.0,
            )

    def arm_joint_ids(self, side: ArmSide) -> list[int]:
        return self._arm_joint_ids[side]

    def reset_arm(self, side: ArmSide, q_rad: np.ndarray) -> None:
        """Teleport an arm (scene resets only) and hold it there."""
        q = checked_joint_targets(self.description.arm(side), q_rad)  # resets bypass the world's command check
        for jid, value in zip(self._arm_joint_ids[side], q):
            self.client.resetJointState(self.body_id, jid, float(value))
        self.drive_arm(side, q)

    def drive_arm(self, side: ArmSide, q: np.ndarray) -> None:
        """Position-control one arm toward targets the caller has already checked, within effort limits."""
        ids = self._arm_joint_ids[side]
        self.client.setJointMotorControlArray(
            self.body_id,
            ids,
            self.client.POSITION_CONTROL,
            targetPositions=q.tolist(),
            forces=self._effort[side],
            positionGains=[_POSITION_GAIN] * 7,
            velocityGains=[_VELOCITY_GAIN] * 7,
        )

    def drive_gripper(self, side: ArmSide, closed: bool) -> None:
        spec = self.description.arm(side)
        driven = self.joint_index[spec.finger_joints[0]]
        target = 0.0 if closed else spec.finger_open_m
        self.client.setJointMotorControl2(
            self.body_id,
            driven,
            self.client.POSITION_CONTROL,
            targetPosition=target,
            force=_FINGER_FORCE_N,
            maxVelocity=0.1,
        )

    def reset_gripper(self, side: ArmSide, closed: bool) -> None:
        spec = self.description.arm(side)
        opening = 0.0 if closed else spec.finger_open_m
        driven, mimic = (self.joint_index[j] for j in spec.finger_joints)
        self.client.resetJointState(self.body_id, driven, opening)
        self.client.resetJointState(self.body_id, mimic, -opening)
        self.drive_gripper(side, closed)

    def arm_joint_states(self, side: ArmSide) -> tuple[np.ndarray, np.ndarray]:
        states = self.client.getJointStates(self.body_id, self._arm_joint_ids[side])
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def finger_opening_m(self, side: ArmSide) -> float:
        driven = self.joint_index[self.description.arm(side).finger_joints[0]]
        return float(self.client.getJointState(self.body_id, driven)[0])

    def joint_positions(self) -> dict[str, float]:
        ids = [self.joint_index[n] for n in self.movable_joints]
        return {n: float(s[0]) for n, s in zip(self.movable_joints, self.client.getJointStates(self.body_id, ids))}

    def link_pose_world(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """URDF link frame (not the centre of mass) in the world: position (3,), quaternion xyzw (4,)."""
        index = self.link_index[link]
        if index == -1:
            pos, quat = self.client.getBasePositionAndOrientation(self.body_id)
            return np.array(pos), np.array(quat)
        state = self.client.getLinkState(self.body_id, index, computeForwardKinematics=True)
        return np.array(state[4]), np.array(state[5])
