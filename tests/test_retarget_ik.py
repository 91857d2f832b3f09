"""The IK baseline retargeter: its kinematics, the linear transfer, the clutch and the registry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from teleop_studio.models import IkRetargeter, IkRetargeterConfig, RetargetError, make_retargeter
from teleop_studio.robot import arm_kinematics, load_baxter
from teleop_studio.robot.fast_kinematics import SerialChainFk
from teleop_studio.types import ArmState, ControllerInput, OperatorFrame, Pose

HEAD = Pose(np.array([0.0, 0.0, 1.6]), np.array([1.0, 0.0, 0.0, 0.0]))
HAND0 = np.array([0.35, -0.25, 1.15])


def frame(seq: int, pos, squeeze=1.0, trigger=0.0, quat=(1.0, 0.0, 0.0, 0.0), head=HEAD, side="right"):
    ctrl = ControllerInput(Pose(np.asarray(pos, dtype=float), np.asarray(quat, dtype=float)), trigger, squeeze)
    return OperatorFrame(t_s=seq / 90, sequence=seq, source="scripted", head=head, **{side: ctrl})


class KinematicArm:
    """A perfect position-controlled arm: measured joints = last target (isolates the retargeter)."""

    def __init__(self, side="right"):
        self.kin = arm_kinematics(side)
        self.q = self.kin.spec.neutral_rad

    def state(self) -> ArmState:
        return ArmState(self.q.copy(), np.zeros(7), self.kin.forward(self.q), 0.02, False, None)


def drive(retargeter, arm, frames, side="right"):
    out = None
    for f in frames:
        out = retargeter.retarget(f, side, arm.state())
        arm.q = out.q_target_rad
    return out


@pytest.mark.parametrize("side", ["left", "right"])
def test_numpy_kinematics_match_pytorch_kinematics(side):
    description = load_baxter()
    fk, kin = SerialChainFk(description, description.arm(side)), arm_kinematics(side)
    rng = np.random.default_rng(0)
    for q in rng.uniform(kin.spec.lower_rad, kin.spec.upper_rad, size=(10, 7)):
        T, J = fk.forward_and_jacobian(q)
        np.testing.assert_allclose(T, kin.forward(q), atol=1e-6)
        np.testing.assert_allclose(J, kin.jacobian(q), atol=1e-6)


def test_engage_without_motion_holds_the_current_pose():
    r, arm = IkRetargeter(), KinematicArm()
    T0 = arm.state().T_base_ee
    out = drive(r, arm, [frame(i, HAND0) for i in range(10)])
    np.testing.assert_allclose(out.q_target_rad, arm.kin.spec.neutral_rad, atol=1e-6)
    np.testing.assert_allclose(arm.kin.forward(out.q_target_rad), T0, atol=1e-6)


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_hand_forward_10cm_moves_gripper_forward_by_scale_times_10cm(scale):
    r, arm = IkRetargeter(IkRetargeterConfig(scale=scale)), KinematicArm()
    T0 = arm.state().T_base_ee
    path = [HAND0 + np.array([0.1 * min(1.0, i / 30), 0.0, 0.0]) for i in range(60)]
    drive(r, arm, [frame(i, p) for i, p in enumerate(path)])
    T1 = arm.kin.forward(arm.q)
    np.testing.assert_allclose(T1[:3, 3] - T0[:3, 3], [0.1 * scale, 0.0, 0.0], atol=0.01)
    np.testing.assert_allclose(T1[:3, :3], T0[:3, :3], atol=0.02)  # orientation unchanged


def test_head_relative_walking_with_the_hand_does_not_move_the_arm():
    r, arm = IkRetargeter(), KinematicArm()
    T0 = arm.state().T_base_ee
    frames = []
    for i in range(40):
        shift = np.array([0.2 * i / 40, 0.0, 0.0])
        head = Pose(HEAD.position_m + shift, HEAD.quat_wxyz)
        frames.append(frame(i, HAND0 + shift, head=head))
    drive(r, arm, frames)
    np.testing.assert_allclose(arm.kin.forward(arm.q)[:3, 3], T0[:3, 3], atol=2e-3)


def test_clutch_reengage_does_not_jump_and_reanchors():
    r, arm = IkRetargeter(), KinematicArm()
    seq = iter(range(1000))
    drive(r, arm, [frame(next(seq), HAND0 + [0.05 * min(1, i / 10), 0, 0]) for i in range(30)])
    p_engaged = arm.kin.forward(arm.q)[:3, 3]
    # Release, move the hand back 20 cm (a "ratchet" stroke), re-engage: the arm must not move.
    out = drive(r, arm, [frame(next(seq), HAND0 - [0.15, 0, 0], squeeze=0.0)])
    assert not r.engaged("right")
    q_before = arm.q.copy()
    out = drive(r, arm, [frame(next(seq), HAND0 - [0.15, 0, 0])])
    np.testing.assert_allclose(out.q_target_rad, q_before, atol=1e-6)
    # And now displacement accumulates from the new anchor.
    drive(r, arm, [frame(next(seq), HAND0 + [-0.15 + 0.05 * min(1, i / 10), 0, 0]) for i in range(30)])
    np.testing.assert_allclose(arm.kin.forward(arm.q)[:3, 3] - p_engaged, [0.05, 0, 0], atol=0.01)


def test_orientation_follows_hand_rotation_since_engage():
    r, arm = IkRetargeter(), KinematicArm()
    R0 = arm.state().T_base_ee[:3, :3]
    angle = math.radians(20)
    quats = [(math.cos(angle * k / 2), 0.0, 0.0, math.sin(angle * k / 2)) for k in np.minimum(1, np.arange(60) / 20)]
    out = drive(r, arm, [frame(i, HAND0, quat=q) for i, q in enumerate(quats)])
    Rz = np.array([[math.cos(angle), -math.sin(angle), 0], [math.sin(angle), math.cos(angle), 0], [0, 0, 1]])
    np.testing.assert_allclose(arm.kin.forward(out.q_target_rad)[:3, :3], Rz @ R0, atol=0.03)


def test_trigger_closes_gripper_and_left_hand_drives_left_arm():
    r, arm = IkRetargeter(), KinematicArm("left")
    out = r.retarget(frame(0, HAND0 * [1, -1, 1], trigger=0.9, side="left"), "left", arm.state())
    assert out.gripper_closed and out.side == "left"
    with pytest.raises(RetargetError, match="no right controller"):
        r.retarget(frame(1, HAND0, side="left"), "right", arm.state())


def test_registry_lists_valid_names():
    assert make_retargeter("ik").name == "ik"
    with pytest.raises(RetargetError, match=r"choose one of \[.*'deep'.*'ik'.*\]"):
        make_retargeter("mlp_v9")
