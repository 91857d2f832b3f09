"""A simulated teleoperator as a live operator source, so people can watch it do a trial in the console.

The headless runner (:mod:`teleop_studio.trials.runner`) steps its operator on a simulated clock; here the
same :class:`~teleop_studio.trials.simulated_operator.SimulatedOperator` runs at real time inside ``serve``:
after each control tick the loop thread shows it the scene (:meth:`WatchedOperator.step`) and it answers
with the frame the loop reads on the next tick. Its frames go through the safety gate and the retargeter
like a headset's; it never commands joints.

Threading: :meth:`step` runs on the loop thread (it reads the world). ``latest`` is a reference read.
Building one costs ~0.5 s (its noise tracks for the whole trial), so build it off the loop thread.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from teleop_studio.operators.source import OperatorSource
from teleop_studio.robot.description import ArmSide
from teleop_studio.sim.scoring import tilt_deg
from teleop_studio.sim.world import SimWorld
from teleop_studio.trials.runner import CLUTCH_RETARGETERS, task_geometry
from teleop_studio.trials.simulated_operator import OperatorProfile, SceneView, SimulatedOperator
from teleop_studio.trials.trial import TrialStatus
from teleop_studio.types import OperatorFrame, RobotState


class WatchedOperator(OperatorSource):
    """One simulated person doing one live trial; no frames until the trial is running."""

    def __init__(
        self,
        profile: OperatorProfile,
        world: SimWorld,
        *,
        retargeter: str,
        arm: ArmSide,
        seed: int,
        time_limit_s: float,
        rate_hz: float,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.name = f"watch:{profile.name}"
        self.profile, self.arm, self.clock = profile, arm, clock
        self._world = world
        box = world.scene.target_object
        assert box is not None  # LiveTrials only exists for the pick-and-place scene
        self._box = box
        self._operator = SimulatedOperator(
            profile,
            task_geometry(world),
            seed,
            clutch=retargeter in CLUTCH_RETARGETERS,
            duration_s=time_limit_s + 5.0,
            rate_hz=rate_hz,
            side=arm,
            robot_origin_xy_m=(float(world.T_world_base[0, 3]), float(world.T_world_base[1, 3])),
        )
        self._frame: OperatorFrame | None = None

    def latest(self) -> OperatorFrame | None:
        return self._frame

    def step(self, trial: TrialStatus, state: RobotState) -> str | None:
        """Loop thread, after the referee's ``observe``: see this tick, make the next frame.

        Returns why the person gave up, or None while they keep trying.
        """
        if trial.phase != "running":
            return None
        t_trial_s = trial.elapsed_s  # simulated seconds since "go", the operator's own trial clock
        T_base_ee = np.asarray(state.arms[self.arm].T_base_ee)
        tip_m = (self._world.T_world_base @ np.append(T_base_ee[:3, 3], 1.0))[:3]  # (3,) world
        box_m, box_quat = self._world.object_pose(self._box)
        self._operator.see(SceneView(t_s=t_trial_s, tip_m=tip_m, box_m=box_m, box_tilt_deg=tilt_deg(box_quat)))
        self._frame = self._operator.act(self.clock(), t_trial_s)
        return self._operator.gave_up

    def stop(self) -> None:
        """No more frames: the gate then holds the arm as it would for a headset that went away."""
        self._frame = None
