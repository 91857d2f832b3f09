"""00 · A headless world: load the real Baxter in pybullet, command an arm, read the gripper pose.

Purpose: the smallest use of the simulation API, without a browser or an operator.
Demonstrates: ``SimWorld``, validated ``ArmCommand``s, the refusal of an out-of-limit command, FK.
"""

from __future__ import annotations

import argparse

import numpy as np

from teleop_studio import ArmCommand, InvalidCommandError, SimWorld, arm_kinematics


def main(seconds: float = 1.0) -> None:
    with SimWorld("pick_and_place") as world:
        arm = world.description.arm("right")
        target = arm.neutral_rad + np.array([0.3, 0.1, 0.0, -0.2, 0.0, 0.2, 0.0])
        world.command(ArmCommand("right", target, gripper_closed=False))
        world.step(int(seconds / world.time_step_s))
        state = world.state().arms["right"]
        print("right gripper in the base frame (m):", np.round(state.T_base_ee[:3, 3], 4))
        print("same from pytorch-kinematics FK:   ", np.round(arm_kinematics("right").forward(state.q_rad)[:3, 3], 4))
        try:
            world.command(ArmCommand("right", np.full(7, 9.0), gripper_closed=False))
        except InvalidCommandError as exc:
            print("refused, as it should be:", str(exc)[:90], "...")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0)
    main(parser.parse_args().seconds)
