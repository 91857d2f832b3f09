"""02 · Teleoperation without a browser: a scripted operator drives the right arm through the safety gate.

Purpose: the control stack end to end (source -> gate -> IK retargeter -> robot), stepped by hand.
Demonstrates: ``GizmoSource`` as an operator, ``ControlLoop.tick`` with an injected clock, gate statuses.
"""

from __future__ import annotations

import argparse

import numpy as np

from teleop_studio import ControlLoop, GizmoSource, LoopConfig, SimWorld, make_retargeter


def main(seconds: float = 2.0) -> None:
    clock = [0.0]
    with SimWorld("pick_and_place") as world:
        gizmo = GizmoSource(clock=lambda: clock[0])
        loop = ControlLoop(world, gizmo, make_retargeter("ik"), LoopConfig(rate_hz=120), clock=lambda: clock[0])
        start = world.state().arms["right"].T_base_ee[:3, 3].copy()
        hand = np.array([0.35, -0.25, 1.15])
        gizmo.set_deadman("right", True)
        for tick in range(int(seconds * 120)):
            clock[0] = tick / 120
            gizmo.set_hand_target("right", hand + [min(0.1, 0.05 * clock[0]), 0.0, 0.0], np.array([1.0, 0, 0, 0]))
            status = loop.tick()
        moved = world.state().arms["right"].T_base_ee[:3, 3] - start
        print(f"right arm: {status.arms['right'].status}; gripper moved {np.round(moved, 3)} m (hand moved +x)")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    main(parser.parse_args().seconds)
