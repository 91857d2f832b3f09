"""The simulated world: Baxter, a scene, grasping and the clock, stepped by pybullet in DIRECT mode.

``SimWorld`` implements the :class:`~teleop_studio.robot.Robot` interface, so the control stack cannot tell
it from a real robot bridge. Commands are validated before anything is touched: a bad command raises and
leaves the previous targets in force.
"""

from __future__ import annotations

import numpy as np

from teleop_studio.sim.quiet import quiet_c_output

with quiet_c_output():  # the import prints pybullet's build banner
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

from teleop_studio.errors import InvalidCommandError, SceneError
from teleop_studio.geometry import transform_from_pos_quat_wxyz, wxyz_from_xyzw, xyzw_from_wxyz
from teleop_studio.robot.description import ARM_SIDES, ArmSide, BaxterDescription, load_baxter
from teleop_studio.robot.interface import Robot
from teleop_studio.robot.limits import checked_joint_targets
from teleop_studio.sim.baxter_body import BaxterBody
from teleop_studio.sim.bodies import create_object
from teleop_studio.sim.grasp import GraspAssist
from teleop_studio.sim.scenes import SceneSpec, make_scene
from teleop_studio.types import ArmCommand, ArmState, RobotState, SensorSnapshot

PHYSICS_RATE_HZ = 240.0


class SimWorld(Robot):
    """One pybullet world holding Baxter and one scene. Not thread-safe: one owner steps it."""

    def __init__(
        self,
        scene: SceneSpec | str = "pick_and_place",
        *,
        physics_rate_hz: float = PHYSICS_RATE_HZ,
        self_collision: bool = True,
        description: BaxterDescription | None = None,
    ):
        if physics_rate_hz <= 0 or not np.isfinite(physics_rate_hz):
            raise SceneError(f"physics_rate_hz must be a positive number, got {physics_rate_hz}")
        self.scene = make_scene(scene) if isinstance(scene, str) else scene
        self.description = description or load_baxter()
        self.time_step_s = 1.0 / physics_rate_hz
        with quiet_c_output():
            self.client = BulletClient(connection_mode=pybullet.DIRECT)
        self.client.setGravity(0, 0, -9.81)
        self.client.setTimeStep(self.time_step_s)
        # 30 solver iterations: grasps and tracking are as stable as with 50 (tests), ~15 % faster steps.
        self.client.setPhysicsEngineParameter(numSolverIterations=30)
        self._floor = self.client.createMultiBody(
            baseMass=0, baseCollisionShapeIndex=self.client.createCollisionShape(self.client.GEOM_PLANE)
        )
        self.robot = BaxterBody(self.client, self.description, self.scene.base_position_m, self_collision)
        self.object_ids = {spec.name: create_object(self.client, spec) for spec in self.scene.objects}
        self._graspable = {s.name: self.object_ids[s.name] for s in self.scene.objects if s.mass_kg > 0 and s.collides}
        link = self.robot.link_index
        prefix = {"left": "l", "right": "r"}
        self.grasp = GraspAssist(
            self.client,
            self.robot.body_id,
            {
                s: (link[f"{prefix[s]}_gripper_l_finger_tip"], link[f"{prefix[s]}_gripper_r_finger_tip"])
                for s in ARM_SIDES
            },
            {s: link[self.description.arm(s).ee_link] for s in ARM_SIDES},
        )
        self.T_world_base = transform_from_pos_quat_wxyz(np.array(self.scene.base_position_m), np.array([1.0, 0, 0, 0]))
        self._T_base_world = np.linalg.inv(self.T_world_base)
        self._targets: dict[ArmSide, np.ndarray] = {}
        self._gripper_closed: dict[ArmSide, bool] = {}
        self.sim_time_s = 0.0
        self.reset()

    # -- lifecycle -------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Arms to neutral, grippers open, every object back where the scene puts it, clock to zero."""
        self.grasp.release_all()
        for side in ARM_SIDES:
            q0 = self.description.arm(side).neutral_rad
            self.robot.reset_arm(side, q0)
            self.robot.reset_gripper(side, closed=False)
            self._targets[side] = q0
            self._gripper_closed[side] = False
        for spec in self.scene.objects:
            self.client.resetBasePositionAndOrientation(
                self.object_ids[spec.name], list(spec.position_m), list(xyzw_from_wxyz(np.asarray(spec.quat_wxyz)))
            )
            self.client.resetBaseVelocity(self.object_ids[spec.name], [0, 0, 0], [0, 0, 0])
        self.sim_time_s = 0.0

    def move_object(self, name: str, position_m: np.ndarray) -> None:
        """Place an object (trial randomization), keeping its orientation upright and at rest."""
        body = self._object_id(name)
        pos = np.asarray(position_m, dtype=np.float64)
        if pos.shape != (3,) or not np.isfinite(pos).all():
            raise InvalidCommandError(f"object position must be 3 finite metres, got {position_m!r}")
        quat_xyzw = self.client.getBasePositionAndOrientation(body)[1]
        self.client.resetBasePositionAndOrientation(body, pos.tolist(), quat_xyzw)
        self.client.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0])

    def close(self) -> None:
        if self.client is not None:
            self.client.disconnect()
            self.client = None  # type: ignore[assignment]

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- commands ----------------------------------------------------------------------------------------
    def command(self, cmd: ArmCommand) -> None:
        """Validate then apply one arm command (raises ``InvalidCommandError``, changing nothing, if bad)."""
        if cmd.side not in ARM_SIDES:
            raise InvalidCommandError(f"unknown arm {cmd.side!r}; choose one of {list(ARM_SIDES)}")
        q = checked_joint_targets(self.description.arm(cmd.side), cmd.q_target_rad)
        if not isinstance(cmd.gripper_closed, (bool, np.bool_)):
            raise InvalidCommandError(f"gripper_closed must be a bool, got {cmd.gripper_closed!r}")
        self._targets[cmd.side] = q
        self.robot.drive_arm(cmd.side, q)
        if self._gripper_closed[cmd.side] != bool(cmd.gripper_closed):
            self._gripper_closed[cmd.side] = bool(cmd.gripper_closed)
            self.robot.drive_gripper(cmd.side, bool(cmd.gripper_closed))

    def set_arm_targets(self, side: ArmSide, q_target_rad: np.ndarray) -> None:
        """Joint targets only; the gripper keeps its last command."""
        self.command(ArmCommand(side, np.asarray(q_target_rad), self._gripper_closed.get(side, False)))

    def set_gripper(self, side: ArmSide, closed: bool) -> None:
        self.command(ArmCommand(side, self._targets[side], closed))

    def arm_targets(self, side: ArmSide) -> np.ndarray:
        return self._targets[side].copy()

    # -- stepping ----------------------------------------------------------------------------------------
    def step(self, n_steps: int = 1) -> None:
        """Advance physics by ``n_steps`` fixed steps, updating grasps after each."""
        for _ in range(n_steps):
            self.robot.follow_mimic_fingers()
            self.client.stepSimulation()
            self.sim_time_s += self.time_step_s
            for side in ARM_SIDES:
                self.grasp.update(side, self._gripper_closed[side], self._graspable)

    # -- state -------------------------------------------------------------------------------------------
    def state(self) -> RobotState:
        arms = {}
        for side in ARM_SIDES:
            q, dq = self.robot.arm_joint_states(side)
            arms[side] = ArmState(
                q_rad=q,
                dq_rad_s=dq,
                T_base_ee=self.link_transform_base(self.description.arm(side).ee_link),
                gripper_opening_m=self.robot.finger_opening_m(side),
                gripper_closed_cmd=self._gripper_closed[side],
                holding=self.grasp.holding(side),
            )
        return RobotState(sim_time_s=self.sim_time_s, arms=arms)

    def link_transform_base(self, link: str) -> np.ndarray:
        """4x4 T_base_link of any robot link, from pybullet."""
        pos, quat_xyzw = self.robot.link_pose_world(link)
        return self._T_base_world @ transform_from_pos_quat_wxyz(pos, wxyz_from_xyzw(quat_xyzw))

    def object_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and wxyz quaternion (4,) of a scene object."""
        pos, quat_xyzw = self.client.getBasePositionAndOrientation(self._object_id(name))
        return np.array(pos), wxyz_from_xyzw(np.array(quat_xyzw))

    def object_aabb(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.client.getAABB(self._object_id(name))
        return np.array(lo), np.array(hi)

    def sensor_snapshot(self) -> SensorSnapshot:
        poses = np.zeros((len(self.scene.objects), 7))
        for i, spec in enumerate(self.scene.objects):
            pos, quat = self.object_pose(spec.name)
            poses[i, :3], poses[i, 3:] = pos, quat
        return SensorSnapshot(
            sim_time_s=self.sim_time_s,
            T_world_base=self.T_world_base.copy(),
            joint_positions=self.robot.joint_positions(),
            object_poses=poses,
        )

    def _object_id(self, name: str) -> int:
        if name not in self.object_ids:
            raise SceneError(f"no object {name!r} in scene {self.scene.name!r}; it has {sorted(self.object_ids)}")
        return self.object_ids[name]
