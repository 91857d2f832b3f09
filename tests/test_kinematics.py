"""FK must agree with pybullet's own link frames to 0.1 mm (the foundation issue's contract)."""

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from teleop_studio.geometry import matrix_from_quat_wxyz, wxyz_from_xyzw
from teleop_studio.robot import arm_kinematics, load_baxter
from teleop_studio.robot.ik import solve_ik
from teleop_studio.sim.baxter_body import BaxterBody


@pytest.fixture(scope="module")
def body():
    client = BulletClient(connection_mode=pybullet.DIRECT)
    yield BaxterBody(client, load_baxter(), (0.0, 0.0, 0.0), self_collision=False)
    client.disconnect()


@pytest.mark.parametrize("side", ["left", "right"])
def test_fk_matches_pybullet_over_1000_configurations(body, side):
    kin = arm_kinematics(side)
    rng = np.random.default_rng(1 if side == "left" else 2)
    q = rng.uniform(kin.spec.lower_rad, kin.spec.upper_rad, size=(1000, 7))  # (1000, 7)
    T = kin.forward(q)  # (1000, 4, 4)
    ids = body.arm_joint_ids(side)
    pos_err, rot_err = [], []
    for qi, Ti in zip(q, T):
        for jid, v in zip(ids, qi):
            body.client.resetJointState(body.body_id, jid, float(v))
        pos, quat = body.link_pose_world(kin.spec.ee_link)
        pos_err.append(np.linalg.norm(Ti[:3, 3] - pos))
        rot_err.append(np.abs(Ti[:3, :3] - matrix_from_quat_wxyz(wxyz_from_xyzw(quat))).max())
    assert max(pos_err) <= 1e-4, f"max FK position error {max(pos_err) * 1000:.4f} mm"
    assert max(rot_err) <= 1e-5


def test_jacobian_matches_finite_differences():
    kin = arm_kinematics("right")
    q = kin.spec.neutral_rad
    J = kin.jacobian(q)
    eps = 1e-6
    for j in range(7):
        dq = np.zeros(7)
        dq[j] = eps
        dp = (kin.forward(q + dq)[:3, 3] - kin.forward(q - dq)[:3, 3]) / (2 * eps)
        np.testing.assert_allclose(J[:3, j], dp, atol=1e-6)


def test_batch_and_single_agree():
    kin = arm_kinematics("left")
    q = np.random.default_rng(3).uniform(kin.spec.lower_rad, kin.spec.upper_rad, size=(5, 7))
    np.testing.assert_allclose(kin.forward(q)[2], kin.forward(q[2]))
    with pytest.raises(AssertionError):
        kin.forward(np.zeros(6))


def test_ik_reaches_a_reachable_pose_within_limits():
    kin = arm_kinematics("right")
    rng = np.random.default_rng(4)
    q_true = rng.uniform(kin.spec.lower_rad * 0.5, kin.spec.upper_rad * 0.5)
    result = solve_ik(kin, kin.forward(q_true), kin.spec.neutral_rad, max_iterations=300)
    assert result.position_error_m < 1e-3
    assert np.all(result.q_rad >= kin.spec.lower_rad) and np.all(result.q_rad <= kin.spec.upper_rad)


def test_rotation_error_is_the_axis_angle_including_half_turns():
    from teleop_studio.geometry import matrix_from_quat_wxyz
    from teleop_studio.robot.ik import rotation_error

    rng = np.random.default_rng(5)
    for angle in (0.0, 0.3, 2.0, np.pi - 1e-7, np.pi):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = matrix_from_quat_wxyz(np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis]))
        e = rotation_error(np.eye(3), R)
        assert np.linalg.norm(e) == pytest.approx(angle, abs=1e-6)
        if angle > 0:
            assert abs(abs(float(e @ axis)) - angle) < 1e-5  # along the axis (either sign at exactly pi)
