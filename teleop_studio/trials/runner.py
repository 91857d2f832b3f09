"""Run one headless trial: a simulated operator -> safety gate -> retargeter -> simulated Baxter, refereed.

Faster than real time: the control loop ticks on a simulated clock (120 Hz, two 240 Hz physics steps per
tick) as fast as the CPU allows, with no sensors rendered. Every trial builds its own pybullet world (~1 s):
a world reset between trials, even with pybullet's saveState/restoreState, kept enough of the previous
trial that the same trial could end differently (measured: a deep-model trial alternated between two
outcomes when repeated in one process), so a result depended on what its worker ran before.
:func:`run_trial` is a plain function of a picklable :class:`TrialSpec`, so a process pool or Ray can run
it anywhere (see :mod:`teleop_studio.trials.schedule`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teleop_studio.control.loop import ControlLoop, LoopConfig
from teleop_studio.models.retargeter import Retargeter
from teleop_studio.operators.source import SlotSource
from teleop_studio.robot.description import ArmSide, load_baxter
from teleop_studio.robot.kinematics import arm_kinematics
from teleop_studio.sim.scoring import tilt_deg
from teleop_studio.sim.world import SimWorld
from teleop_studio.trials.operator_policy import TaskGeometry
from teleop_studio.trials.reference_retargeters import ConstantRetargeter, TrainerRetargeter
from teleop_studio.trials.simulated_operator import OperatorProfile, SceneView, SimulatedOperator
from teleop_studio.trials.trial import PickPlaceTrial, TrialConfig, TrialResult
from teleop_studio.trials.trial_recording import TrialRecorder
from teleop_studio.types import RobotState

LOOP_RATE_HZ = 120.0
# Retargeters that follow the hand's motion since the deadman was pressed (a clutch); the operator may
# re-clutch with these. The learned correspondence models and the references are absolute maps.
CLUTCH_RETARGETERS = frozenset({"ik"})
_START_CLOCK_S = 1000.0  # any origin works; a non-zero one catches code that confuses clock and trial time


@dataclass(frozen=True)
class TrialSpec:
    """Everything one trial needs, picklable: who, with what, which repetition, and its seed."""

    retargeter: str
    operator: OperatorProfile
    trial_index: int  # repetition for this (retargeter, operator) pair
    seed: int  # box placement and the operator's noise; shared across retargeters (paired design)
    order_index: int = 0  # position in the operator's randomized session
    time_limit_s: float = 60.0
    box_jitter_m: float = 0.02
    record_path: Path | None = None


@dataclass(frozen=True)
class TrialRun:
    """A finished trial with its cost."""

    spec: TrialSpec
    result: TrialResult
    sim_s: float  # simulated seconds run (the trial plus nothing else)
    wall_s: float
    operator_phase: str  # where the operator's plan stood at the end (explains failures)
    clutch_cycles: int  # re-clutches (clutched retargeters only)

    def to_row(self) -> dict[str, float | int | str | bool | None]:
        return {
            **self.result.to_row(),
            "order_index": self.spec.order_index,
            "operator_phase_at_end": self.operator_phase,
            "clutch_cycles": self.clutch_cycles,
            "sim_s": round(self.sim_s, 3),
            "wall_s": round(self.wall_s, 3),
        }


class _SimClock:
    def __init__(self, t_s: float) -> None:
        self.t_s = t_s

    def __call__(self) -> float:
        return self.t_s


def build_retargeter(name: str, operator: OperatorProfile) -> Retargeter:
    """The references by name (they need the operator's body), every other name from the registry."""
    if name == "constant":
        return ConstantRetargeter()
    if name == "trainer":
        return TrainerRetargeter(operator.body, operator.habit)
    from teleop_studio.models.registry import make_retargeter

    return make_retargeter(name)


def task_geometry(world: SimWorld, arm: ArmSide = "right") -> TaskGeometry:
    """What an operator knows of the scene, including how a gripper that grasps the box is turned (as at
    Baxter's neutral pose: pointing down, fingers across the box, as the scripted pick holds it)."""
    scene = world.scene
    T_base_ee = arm_kinematics(arm).forward(load_baxter().arm(arm).neutral_rad)
    R_world_grasp = world.T_world_base[:3, :3] @ T_base_ee[:3, :3]
    assert scene.table_top_z_m is not None and scene.target_zone is not None and scene.target_object is not None
    return TaskGeometry(
        table_top_z_m=scene.table_top_z_m,
        box_half_height_m=scene.object(scene.target_object).size_m[2],
        zone_center_xy_m=scene.target_zone.center_xy_m,
        zone_half_size_xy_m=scene.target_zone.half_size_xy_m,
        grasp_R_world=R_world_grasp,
    )


def run_trial(spec: TrialSpec) -> TrialRun:
    """Run one trial to its outcome in this process and return the verdict (the runner measures, it never judges)."""
    wall0 = time.perf_counter()
    world = SimWorld("pick_and_place")  # a fresh one per trial: see the module docstring
    arm: ArmSide = "right"
    trial = PickPlaceTrial(
        world,
        TrialConfig(
            time_limit_s=spec.time_limit_s,
            seed=spec.seed,
            box_jitter_m=spec.box_jitter_m,
            arm=arm,
            retargeter=spec.retargeter,
            operator=spec.operator.name,
            trial_index=spec.trial_index,
        ),
    )
    trial.reset()
    retargeter = build_retargeter(spec.retargeter, spec.operator)
    clock, source = _SimClock(_START_CLOCK_S), SlotSource("simulated-operator")
    config = LoopConfig(rate_hz=LOOP_RATE_HZ, sides=(arm,), wake_on_input=False)
    loop = ControlLoop(world, source, retargeter, config, clock=clock)  # a fresh gate: nothing remembered
    operator = SimulatedOperator(
        spec.operator,
        task_geometry(world),
        spec.seed,
        clutch=spec.retargeter in CLUTCH_RETARGETERS,
        duration_s=spec.time_limit_s + 5.0,
        rate_hz=LOOP_RATE_HZ,
        robot_origin_xy_m=(float(world.T_world_base[0, 3]), float(world.T_world_base[1, 3])),
    )
    recorder = TrialRecorder.open(spec.record_path, spec, world) if spec.record_path is not None else None
    try:
        sim0 = world.sim_time_s
        trial.start(sim0)
        operator.see(_view(world, world.state(), sim0, arm))
        max_ticks = int((spec.time_limit_s + 2.0) * LOOP_RATE_HZ)
        for _ in range(max_ticks):
            frame = operator.act(clock(), world.sim_time_s - sim0)
            source.slot.put(frame)
            loop.tick()
            status = trial.observe_loop(loop)
            state = loop.robot_state()
            operator.see(_view(world, state, sim0, arm))
            if recorder is not None:
                recorder.tick(clock(), frame, loop, trial)
            if operator.gave_up is not None and status.phase != "done":
                trial.give_up(f"the operator gave up: {operator.gave_up}")
            if trial.status().phase == "done":
                break
            clock.t_s += 1.0 / LOOP_RATE_HZ
        result = trial.result()
        if result is None:  # the referee always ends by the limit; reaching here is a referee bug
            raise AssertionError(f"trial {spec} did not end within {max_ticks} ticks")
        sim_s = world.sim_time_s - sim0
    finally:
        if recorder is not None:
            recorder.close(clock(), trial)
        world.close()
    return TrialRun(
        spec=spec,
        result=result,
        sim_s=sim_s,
        wall_s=time.perf_counter() - wall0,
        operator_phase=operator.phase,
        clutch_cycles=operator.hand.clutch_cycles,
    )


def _view(world: SimWorld, state: RobotState, sim0: float, arm: ArmSide) -> SceneView:
    T_base_ee = np.asarray(state.arms[arm].T_base_ee)
    tip = (world.T_world_base @ np.append(T_base_ee[:3, 3], 1.0))[:3]
    R_tip = world.T_world_base[:3, :3] @ T_base_ee[:3, :3]
    box = world.scene.target_object
    assert box is not None
    box_m, box_quat = world.object_pose(box)
    return SceneView(
        t_s=state.sim_time_s - sim0,
        tip_m=tip,
        box_m=box_m,
        box_tilt_deg=tilt_deg(box_quat),
        R_tip=R_tip,
    )
