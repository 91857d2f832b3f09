"""A scripted pick-and-place straight in joint space (IK waypoints), bypassing any operator.

It exists to exercise the world, the grasp and the scorer end to end (tests, the headless demo, the
bench's "arms moving" case). Trials with simulated *operators* go through the whole teleoperation
pipeline instead; this script never stands in for them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from teleop_studio.robot.description import ArmSide
from teleop_studio.robot.ik import solve_ik
from teleop_studio.robot.kinematics import arm_kinematics
from teleop_studio.sim.world import SimWorld


@dataclass(frozen=True)
class Waypoint:
    position_world_m: np.ndarray  # (3,) tool tip goal
    gripper_closed: bool
    duration_s: float


def pick_place_waypoints(world: SimWorld, release_height_m: float = 0.005) -> list[Waypoint]:
    """Above A, down, close, up, over B, down to ``release_height_m`` above the placing height, open, up."""
    scene = world.scene
    assert scene.target_object and scene.target_zone
    box = world.object_pose(scene.target_object)[0]
    zone = np.array([*scene.target_zone.center_xy_m, box[2]])
    up = np.array([0.0, 0.0, 0.15])
    return [
        Waypoint(box + up, False, 1.0),
        Waypoint(box, False, 1.0),
        Waypoint(box, True, 0.5),
        Waypoint(box + up, True, 1.0),
        Waypoint(zone + up, True, 1.5),
        Waypoint(zone + [0, 0, release_height_m], True, 1.0),
        Waypoint(zone + [0, 0, release_height_m], False, 0.5),
        Waypoint(zone + up, False, 1.0),
    ]


def run_waypoints(
    world: SimWorld,
    waypoints: list[Waypoint],
    side: ArmSide = "right",
    on_step: Callable[[SimWorld], None] | None = None,
) -> Iterator[int]:
    """Drive one arm through the waypoints with joint-space ramps; yields each waypoint's index when reached."""
    kin = arm_kinematics(side)
    R_tool = kin.forward(world.state().arms[side].q_rad)[:3, :3]  # keep the neutral (pointing-down) orientation
    T_base_world = np.linalg.inv(world.T_world_base)
    for index, wp in enumerate(waypoints):
        goal = np.eye(4)
        goal[:3, :3] = R_tool
        goal[:3, 3] = (T_base_world @ np.append(wp.position_world_m, 1.0))[:3]
        q_start = world.arm_targets(side)
        q_goal = solve_ik(kin, goal, q_start).q_rad
        steps = max(1, int(round(wp.duration_s / world.time_step_s)))
        world.set_gripper(side, wp.gripper_closed)
        for i in range(1, steps + 1):
            s = i / steps
            blend = s * s * (3 - 2 * s)  # smoothstep: no velocity jumps at the waypoints
            world.set_arm_targets(side, q_start + (q_goal - q_start) * blend)
            world.step()
            if on_step is not None:
                on_step(world)
        yield index
