import numpy as np
import pytest

from teleop_studio import ArmCommand, InvalidCommandError, SceneError
from teleop_studio.sim.scenes import make_scene
from teleop_studio.sim.scoring import PickPlaceScorer
from teleop_studio.sim.scripted_pick import pick_place_waypoints, run_waypoints
from teleop_studio.sim.world import SimWorld


@pytest.fixture(scope="module")
def world():
    with SimWorld("pick_and_place") as w:
        yield w


@pytest.fixture
def fresh(world):
    world.reset()
    return world


@pytest.mark.parametrize(
    "bad",
    [
        np.full(7, np.nan),
        np.array([0, 0, 0, np.inf, 0, 0, 0.0]),
        np.zeros(6),
        np.zeros((1, 7)),
        np.array([5.0, 0, 0, 0, 0, 0, 0]),  # s0 beyond +1.70 rad
        np.array([0, 0, 0, -1.0, 0, 0, 0]),  # e1 below -0.05 rad
    ],
)
def test_bad_targets_raise_and_change_nothing(fresh, bad):
    before_targets = fresh.arm_targets("right")
    before_q = fresh.state().arms["right"].q_rad
    with pytest.raises(InvalidCommandError):
        fresh.command(ArmCommand("right", bad, gripper_closed=True))
    np.testing.assert_array_equal(fresh.arm_targets("right"), before_targets)
    fresh.step(60)
    after = fresh.state().arms["right"]
    assert not after.gripper_closed_cmd
    np.testing.assert_allclose(after.q_rad, before_q, atol=2e-3)


def test_unknown_arm_and_object_errors_list_choices(fresh):
    with pytest.raises(InvalidCommandError, match="left"):
        fresh.command(ArmCommand("middle", np.zeros(7), False))  # type: ignore[arg-type]
    with pytest.raises(SceneError, match="box"):
        fresh.object_pose("teapot")
    with pytest.raises(SceneError, match="pick_and_place"):
        make_scene("moon")


def test_arm_tracks_targets_and_mimic_finger_follows(fresh):
    q = fresh.description.arm("right").neutral_rad + np.array([0.2, 0.1, 0, -0.2, 0, 0.2, 0])
    fresh.set_arm_targets("right", q)
    fresh.set_gripper("right", True)
    fresh.step(480)
    np.testing.assert_allclose(fresh.state().arms["right"].q_rad, q, atol=5e-3)
    joints = fresh.robot.joint_positions()
    assert joints["r_gripper_l_finger_joint"] == pytest.approx(-joints["r_gripper_r_finger_joint"], abs=1e-3)
    fresh.set_gripper("right", False)
    fresh.step(240)
    joints = fresh.robot.joint_positions()
    assert joints["r_gripper_l_finger_joint"] > 0.018
    assert joints["r_gripper_r_finger_joint"] == pytest.approx(-joints["r_gripper_l_finger_joint"], abs=1e-3)


def test_srdf_pairs_keep_neutral_pose_free_of_self_contacts(fresh):
    fresh.step(10)
    body = fresh.robot.body_id
    assert fresh.client.getContactPoints(bodyA=body, bodyB=body) == ()


def test_pick_and_place_succeeds(fresh):
    scorer = PickPlaceScorer(fresh)
    statuses = []
    for index in run_waypoints(fresh, pick_place_waypoints(fresh)):
        statuses.append((index, scorer.update()))
    carried = statuses[4][1]
    assert carried.lifted and carried.held and not carried.in_zone
    final = scorer.update()
    assert final.success and final.in_zone and not final.held and not final.dropped
    assert 7.0 < final.elapsed_s < 8.0


def test_dropping_half_way_fails(fresh):
    scorer = PickPlaceScorer(fresh)
    waypoints = pick_place_waypoints(fresh)
    carry = waypoints[4]
    midway = (waypoints[3].position_world_m + carry.position_world_m) / 2
    plan = waypoints[:4] + [type(carry)(midway, True, 0.8), type(carry)(midway, False, 1.5)]
    for _ in run_waypoints(fresh, plan, on_step=lambda _w: scorer.update()):
        pass
    fresh.step(240)
    final = scorer.update()
    assert final.ever_lifted and not final.held
    assert final.dropped and not final.success


def test_open_gripper_never_grasps(fresh):
    waypoints = pick_place_waypoints(fresh)
    plan = [waypoints[0], waypoints[1], type(waypoints[0])(waypoints[3].position_world_m, False, 1.0)]
    for _ in run_waypoints(fresh, plan):
        pass
    assert fresh.state().arms["right"].holding is None
    assert fresh.object_pose("box")[0][2] < 0.80
