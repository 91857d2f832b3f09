import itertools

import numpy as np
import pytest

from teleop_studio.robot import arm_kinematics
from teleop_studio.robot.ik import solve_ik
from teleop_studio.sim.scenes import (
    SCENES,
    angle_between_from_deg,
    kitchen_island_scene,
    make_scene,
    pick_and_place_scene,
)
from teleop_studio.sim.world import SimWorld


def test_kitchen_island_has_the_ten_study_objects_some_close_in_view():
    scene = kitchen_island_scene()
    names = {o.name for o in scene.objects} - {"island"}
    assert names == {
        "lettuce",
        "tomato",
        "bowl",
        "bread",
        "apple",
        "mug",
        "water_bottle",
        "drill",
        "hammer",
        "first_aid_kit",
    }
    eye = np.array(scene.viewer_eye_m)
    centres = [np.array(o.position_m) for o in scene.objects if o.name in names]
    angles = [angle_between_from_deg(eye, a, b) for a, b in itertools.combinations(centres, 2)]
    assert sum(a < 20.0 for a in angles) >= 5  # gaze from head pose is ambiguous between these
    assert max(angles) > 30.0


def test_pick_and_place_targets_reachable_by_the_right_arm():
    scene = pick_and_place_scene()
    kin = arm_kinematics("right")
    T_down = kin.forward(kin.spec.neutral_rad)
    base = np.array(scene.base_position_m)
    box = np.array(scene.object("box").position_m)
    zone = np.array([*scene.target_zone.center_xy_m, box[2]])
    for target in (box, zone, box + [0, 0, 0.15], zone + [0, 0, 0.15]):
        goal = T_down.copy()
        goal[:3, 3] = target - base
        assert solve_ik(kin, goal, kin.spec.neutral_rad).position_error_m < 2e-3


@pytest.mark.parametrize("name", sorted(SCENES))
def test_every_scene_builds_and_settles(name):
    with SimWorld(make_scene(name)) as world:
        world.step(240)
        for spec in world.scene.objects:
            pos, _ = world.object_pose(spec.name)
            assert np.isfinite(pos).all()
            if spec.mass_kg > 0:  # nothing falls off the table when left alone
                assert pos[2] > 0.7, spec.name
        snap = world.sensor_snapshot()
        assert snap.object_poses.shape == (len(world.scene.objects), 7)
        assert "right_s0" in snap.joint_positions
