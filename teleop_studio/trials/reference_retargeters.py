"""Two reference retargeters that bracket every real one in the trials: a dead arm and a perfect correspondence.

- ``constant``: always proposes Baxter's neutral pose. Nothing the operator does moves the arm, so it must
  score 0 % success; if it does not, the referee is broken.
- ``trainer``: the synthetic trainer's own mapping (``synthetic_trainer.mirror_targets`` then
  ``track_with_ik``), rebuilt from the *operator's own* body and elbow habit, without the trainer's delay,
  imprecision and bias. It is the correspondence the learned models try to learn from data, made exact,
  so it should be the fastest of the absolute maps. Like the trainer's hands (the data's labels are smooth),
  it follows through a short first-order lag (``SMOOTHING_S``): solved per 120 Hz frame from tracker-noisy
  poses, the IK alone jitters by ~1 rad/s rms at rest, which no trainer's arm does.

The runner builds these itself (they need the operator's body); everything else comes from the registry.
"""

from __future__ import annotations

import numpy as np

from teleop_studio.data import synthetic_humans as humans
from teleop_studio.data import synthetic_trainer as trainer_model
from teleop_studio.geometry import matrix_from_quat_wxyz
from teleop_studio.models.retargeter import Retargeter, RetargetOutput
from teleop_studio.robot.description import ARM_SIDES, ArmSide, BaxterDescription, load_baxter
from teleop_studio.types import ArmState, OperatorFrame

REFERENCE_RETARGETERS = ("constant", "trainer")
_TRIGGER_CLOSES = 0.5  # as every registered retargeter: trigger > 0.5 closes the gripper
_ORIENTATION_WEIGHT = 0.3  # the middle of the synthetic trainers' 0.2-0.4
_SETTLE_ITERATIONS = 25
SMOOTHING_S = 0.05  # far below the trainers' own 0.15-0.3 s catch-up; removes per-frame IK jitter only


class ConstantRetargeter(Retargeter):
    """Always the neutral pose; the gripper still follows the trigger."""

    name = "constant"

    def __init__(self, description: BaxterDescription | None = None):
        description = description or load_baxter()
        self._q = {side: description.arm(side).neutral_rad for side in ARM_SIDES}

    def _retarget(self, frame: OperatorFrame, side: ArmSide, arm: ArmState) -> RetargetOutput:
        ctrl = getattr(frame, side)
        return RetargetOutput(side, self._q[side].copy(), bool(ctrl.trigger > _TRIGGER_CLOSES))


class TrainerRetargeter(Retargeter):
    """The trainer's arm-posture mirroring for one known body: the 'perfect' absolute correspondence.

    The arm posture is reconstructed from the frame alone: the wrist from the grip pose and the body's grip
    offset, the shoulder from the headset pose and the body's proportions (the head sits on the neck above
    the shoulder line), the elbow from the person's swivel habit.
    """

    name = "trainer"

    def __init__(self, body: humans.BodyModel, habit: humans.ElbowHabit, description: BaxterDescription | None = None):
        description = description or load_baxter()
        self.body, self.habit = body, habit
        self.kin = {side: trainer_model.ArmPointKinematics(description, description.arm(side)) for side in ARM_SIDES}
        self.trainer = trainer_model.TrainerModel(
            delay_s=0.0,
            time_constant_s=0.0,
            imprecision_rad=0.0,
            imprecision_corr_s=1.0,
            bias_rad=(0.0,) * 7,
            swivel_bias_rad=0.0,
            orientation_weight=_ORIENTATION_WEIGHT,
        )
        self._q: dict[ArmSide, np.ndarray] = {}  # warm start: the previous solution
        self._started: set[ArmSide] = set()
        self._q_out: dict[ArmSide, np.ndarray] = {}  # the smoothed proposal
        self._t_last: dict[ArmSide, float] = {}

    def reset(self, side: ArmSide | None = None) -> None:
        for s in ARM_SIDES if side is None else (side,):
            self._q.pop(s, None)
            self._q_out.pop(s, None)

    def posture(self, frame: OperatorFrame, side: ArmSide) -> humans.ArmPosture:
        """The operator's arm as the frame shows it, batch of one."""
        body = self.body
        ctrl = getattr(frame, side)
        R_hand = matrix_from_quat_wxyz(np.asarray(ctrl.grip.quat_wxyz))  # (3, 3)
        wrist = np.asarray(ctrl.grip.position_m) - body.grip_offset_m * R_hand[:, 0]  # (3,)
        R_head = matrix_from_quat_wxyz(np.asarray(frame.head.quat_wxyz))
        eye_from_neck = np.array([body.eye_forward_m + 0.04, 0.0, body.eye_height_m - body.shoulder_height_m - 0.08])
        neck = np.asarray(frame.head.position_m) - R_head @ eye_from_neck
        shoulder = neck + np.array([0.0, humans.outward(side) * body.shoulder_width_m / 2, -0.08])  # (3,)
        wrist = humans.clamp_to_reach(body, shoulder[None], wrist[None])  # (1, 3)
        elbow = humans.elbow_position(body, self.habit, side, shoulder[None], wrist)
        return humans.ArmPosture(shoulder_m=shoulder[None], elbow_m=elbow, wrist_m=wrist, R_hand=R_hand[None])

    def _retarget(self, frame: OperatorFrame, side: ArmSide, arm: ArmState) -> RetargetOutput:
        kin = self.kin[side]
        targets = trainer_model.mirror_targets(self.posture(frame, side), kin, self.trainer)
        q_start = self._q.get(side)
        if q_start is None and side in self._started:  # after a hold: resume from where the arm is
            q_start = np.asarray(arm.q_rad, dtype=np.float64)
        elif q_start is None:  # the very first frame: converge from the trainer's rest posture, as it does
            self._started.add(side)
            q_start = trainer_model.rest_posture_rad(side)
            targets = trainer_model.MirrorTargets(
                *(np.repeat(getattr(targets, f), _SETTLE_ITERATIONS, 0) for f in ("elbow_m", "wrist_m", "R_tip"))
            )
        q = trainer_model.track_with_ik(kin, targets, q_start, self.trainer.orientation_weight)[-1]  # (7,)
        self._q[side] = q
        q_out = self._smoothed(side, q, frame.t_s)
        ctrl = getattr(frame, side)
        return RetargetOutput(side, q_out.copy(), bool(ctrl.trigger > _TRIGGER_CLOSES))

    def _smoothed(self, side: ArmSide, q: np.ndarray, t_s: float) -> np.ndarray:
        previous, t_last = self._q_out.get(side), self._t_last.get(side, t_s)
        self._t_last[side] = t_s
        if previous is None:
            self._q_out[side] = q
            return q
        dt = min(max(t_s - t_last, 0.0), 0.1)
        alpha = dt / (SMOOTHING_S + dt) if dt > 0 else 0.0
        self._q_out[side] = previous + alpha * (q - previous)  # (7,)
        return self._q_out[side]
