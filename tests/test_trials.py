"""The pick-and-place trials: the referee, the simulated operators, the schedule, the table and the CLI.

Fast tests check the referee on scripted physics (it never commands the robot: the tests move the world
themselves), the operator's parts, and a whole trial or two of a few simulated seconds. The slow tests run
full trials through the pipeline and check what the runner must show: a constant pose never succeeds,
the IK baseline does.
"""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

import numpy as np
import pytest

from teleop_studio.control.loop import ControlLoop, LoopConfig
from teleop_studio.data import DemoReader
from teleop_studio.errors import TeleopError
from teleop_studio.geometry import xyzw_from_wxyz
from teleop_studio.operators.source import SlotSource
from teleop_studio.sim.scripted_pick import pick_place_waypoints, run_waypoints
from teleop_studio.sim.world import SimWorld
from teleop_studio.trials.cli import TrialCommand, TrialCommandError
from teleop_studio.trials.hand_motion import HandController, HandStyle
from teleop_studio.trials.mental_model import MentalModel, matrix_from_rotvec, rotvec_from_matrix
from teleop_studio.trials.operator_body import OperatorBody, draw_tracks
from teleop_studio.trials.operator_policy import Percept, TaskGeometry, TaskPolicy, grasp_turn_error
from teleop_studio.trials.reference_retargeters import ConstantRetargeter
from teleop_studio.trials.runner import TrialRun, TrialSpec, run_trial
from teleop_studio.trials.schedule import plan_trials, run_trials
from teleop_studio.trials.simulated_operator import OperatorConfigError, OperatorStyle, make_operators
from teleop_studio.trials.table import summarize, table_iv_markdown, wilson_interval, write_outputs
from teleop_studio.trials.trial import PickPlaceTrial, TrialConfig, TrialError, TrialMetrics, TrialResult

OPERATORS = make_operators(2, seed=0)


@pytest.fixture(scope="module")
def world():
    with SimWorld("pick_and_place") as w:
        yield w


# -- the referee ----------------------------------------------------------------------------------------------


def test_trial_config_rejects_impossible_values():
    for bad in ({"time_limit_s": 0.0}, {"box_jitter_m": -0.01}, {"countdown_s": math.inf}, {"arm": "middle"}):
        with pytest.raises(TrialError):
            TrialConfig(**bad)  # type: ignore[arg-type]
    assert issubclass(TrialError, TeleopError)


def test_reset_places_the_box_near_a_by_seed_and_start_needs_a_reset(world):
    trial = PickPlaceTrial(world, TrialConfig(seed=3))
    first = trial.reset()
    again = trial.reset()
    other = trial.reset(TrialConfig(seed=4))
    np.testing.assert_allclose(first, again)
    assert np.linalg.norm(first[:2] - other[:2]) > 1e-4
    a_xy = np.array(world.scene.object("box").position_m[:2])
    assert np.all(np.abs(first[:2] - a_xy) <= 0.02 + 1e-9)
    trial.start()
    with pytest.raises(TrialError, match="reset"):
        trial.start()


def test_a_scripted_pick_and_place_is_a_success_with_metrics(world):
    trial = PickPlaceTrial(world, TrialConfig(seed=1, retargeter="scripted", operator="none"))
    trial.reset()
    trial.start()
    for _ in run_waypoints(world, pick_place_waypoints(world), on_step=lambda w: trial.observe()):
        pass
    for _ in range(200):
        world.step()
        trial.observe()
    result = trial.result()
    assert result is not None and result.outcome == "success", result
    assert 4.0 < result.time_s < 8.0
    m = result.metrics
    assert m.grasp_attempts == 1 and m.grasps == 1 and m.min_box_distance_m < 0.01 and m.path_length_m > 0.5
    names = [e.name for e in trial.events()]
    assert names[:2] == ["reset", "running"] and names[-1] == "outcome" and "grasp" in names
    row = result.to_row()
    assert row["outcome"] == "success" and row["retargeter"] == "scripted"
    assert {"time_s", "path_length_m", "min_box_distance_m", "velocity_clamps", "approach_tilt_deg"} <= set(row)
    assert m.approach_tilt_deg is not None and m.approach_tilt_deg < 8.0  # the scripted pick comes down upright
    json.dumps(row)  # flat and serializable


def test_nothing_happening_times_out_at_the_limit(world):
    trial = PickPlaceTrial(world, TrialConfig(time_limit_s=0.5, countdown_s=0.25))
    trial.reset()
    trial.start()
    assert trial.status().phase == "countdown"
    while trial.status().phase != "done":
        world.step(4)
        trial.observe()
    result = trial.result()
    assert result is not None and result.outcome == "timeout" and result.time_s == pytest.approx(0.5)
    assert "never closed" in result.reason
    assert world.sim_time_s == pytest.approx(0.75, abs=0.02)  # the countdown does not count


def test_a_tipped_box_is_knocked_over_after_the_confirmation_time(world):
    trial = PickPlaceTrial(world, TrialConfig(confirm_s=0.2))
    position = trial.reset()
    trial.start()
    lying = xyzw_from_wxyz(np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]))  # 90 deg about x
    world.client.resetBasePositionAndOrientation(world.object_ids["box"], list(position - [0, 0, 0.015]), lying)
    statuses = []
    while trial.status().phase != "done":
        world.step(2)
        statuses.append(trial.observe())
    result = trial.result()
    assert result is not None and result.outcome == "knocked_over"
    assert statuses[0].phase == "running"  # not at once: the outcome must persist confirm_s


def test_estop_ends_the_trial_and_give_up_works_from_another_thread(world):
    world.reset()
    source = SlotSource("test")
    loop = ControlLoop(world, source, ConstantRetargeter(), LoopConfig(sides=("right",), wake_on_input=False))
    trial = PickPlaceTrial(world)
    trial.reset()
    trial.start()
    loop.tick()
    assert trial.observe_loop(loop).phase == "running"
    loop.request_estop("test e-stop")
    loop.tick()
    status = trial.observe_loop(loop)
    result = trial.result()
    assert status.phase == "done" and result is not None and result.outcome == "estopped"
    assert "test e-stop" in result.reason

    trial.reset()
    trial.start()
    thread = threading.Thread(target=trial.give_up, args=("bored",))
    thread.start()
    thread.join()
    result = trial.result()
    assert result is not None and result.outcome == "gave_up" and result.reason == "bored"


# -- the simulated operator's parts ---------------------------------------------------------------------------


def test_operators_are_distinct_seeded_and_validated():
    again = make_operators(2, seed=0)
    assert [o.name for o in OPERATORS] == ["operator_0_careful", "operator_1_brisk"]
    assert again == OPERATORS
    a, b = OPERATORS
    assert a.body != b.body and a.style.hand.speed_m_s != b.style.hand.speed_m_s
    assert a.style.visual_delay_s != b.style.visual_delay_s
    assert len({o.name for o in make_operators(4, seed=1)}) == 4
    with pytest.raises(OperatorConfigError):
        OperatorStyle(visual_delay_s=2.0)


def test_operator_frames_are_well_formed_and_start_at_the_demonstrators_neutral():
    op = OPERATORS[0]
    tracks = draw_tracks(np.random.default_rng(0), op.habit, 2.0, 120.0, 0.3)
    body = OperatorBody(op.body, op.habit, tracks)
    frame = body.frame(10.0, 1, body.neutral_wrist_m(), squeeze=1.0, trigger=0.0, trial_t_s=0.5)
    assert frame.right is not None and frame.left is not None and frame.source == "scripted"
    for pose in (frame.head, frame.right.grip, frame.left.grip):
        assert np.isfinite(pose.position_m).all() and np.linalg.norm(pose.quat_wxyz) == pytest.approx(1.0, abs=1e-9)
    rel = np.asarray(frame.right.grip.position_m) - np.asarray(frame.head.position_m)
    assert 0.3 < rel[0] < 0.8 and -0.6 < rel[2] < -0.2  # in front of and below the eyes
    assert frame.right.squeeze == 1.0 and frame.left.squeeze == 0.0


def test_mental_model_starts_as_identity_and_learns_a_gain():
    model = MentalModel()
    np.testing.assert_allclose(model.stroke_for(np.array([0.05, 0.0, 0.0])), [0.05 / (1 + 0.15**2), 0, 0])
    hand = np.zeros(3)
    model.observe(hand, np.zeros(3))
    rng = np.random.default_rng(0)
    for _ in range(20):  # a mapping that doubles every hand motion
        hand = hand + rng.normal(0, 0.04, 3)
        model.observe(hand, 2.0 * hand)
    np.testing.assert_allclose(model.J, 2.0 * np.eye(3), atol=0.15)


def test_rotation_vectors_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(50):
        r = rng.normal(size=3)
        r *= rng.uniform(0.0, 3.1) / np.linalg.norm(r)
        np.testing.assert_allclose(rotvec_from_matrix(matrix_from_rotvec(r)), r, atol=1e-6)


def test_the_grasp_turn_error_is_the_tilt_and_the_yaw_modulo_a_quarter_turn():
    R_goal = matrix_from_rotvec(np.array([np.pi, 0.0, 0.0]))  # pointing straight down
    quarter = matrix_from_rotvec(np.array([0.0, 0.0, np.pi / 2])) @ R_goal  # fingers turned 90 deg: as good
    np.testing.assert_allclose(grasp_turn_error(R_goal, quarter), 0.0, atol=1e-9)
    tilted = matrix_from_rotvec(np.array([0.3, 0.0, 0.1])) @ R_goal
    error = grasp_turn_error(R_goal, tilted)
    np.testing.assert_allclose(grasp_turn_error(R_goal, matrix_from_rotvec(error) @ tilted), 0.0, atol=1e-9)
    assert math.degrees(float(np.linalg.norm(error))) == pytest.approx(math.degrees(0.316), abs=0.1)


def test_turning_the_gripper_upright_counts_as_progress_and_gates_the_descent():
    R_goal = matrix_from_rotvec(np.array([np.pi, 0.0, 0.0]))
    geometry = TaskGeometry(0.0, 0.03, (0.7, 0.0), (0.06, 0.06), grasp_R_world=R_goal)
    policy = TaskPolicy(geometry)
    box = np.array([0.7, -0.3, 0.03])
    above = box + np.array([0.0, 0.0, 0.09])  # at the hover point, the tip not moving
    for i in range(60):  # 30 s above the box, the gripper turning upright 1 degree every 0.5 s
        tilt = math.radians(max(0.0, 40.0 - i))
        seen = Percept(0.5 * i, above, box, R_tip=matrix_from_rotvec(np.array([tilt, 0.0, 0.0])) @ R_goal)
        intent = policy.decide(0.5 * i, seen)
        assert intent.gave_up is None, intent.gave_up
        if math.degrees(tilt) > 10.0:
            assert intent.phase == "reach"  # not down while tilted and still improving
    assert policy.phase in ("descend", "close")


def test_the_box_is_let_go_only_once_it_is_seen_resting():
    geometry = TaskGeometry(0.0, 0.03, (0.7, 0.0), (0.06, 0.06))
    policy = TaskPolicy(geometry)
    policy._go("lower", 0.0)  # carried over zone B and lowered: the box just above the table
    down = np.array([0.7, 0.0, 0.03 + 0.004])
    dt = 1 / 120
    for i in range(120):  # one second down but bouncing 6 mm between looks: still moving, keep holding
        box = down + np.array([0.0, 0.0, 0.006 * (i % 2)])
        intent = policy.decide(i * dt, Percept(i * dt, box + [0.0, 0.0, 0.02], box))
        assert intent.phase == "lower" and intent.trigger == 1.0
    t0 = 120 * dt
    released_at = None
    for i in range(120):  # then resting: let go after ~0.25 s of seeing it still
        t = t0 + i * dt
        if policy.decide(t, Percept(t, down + [0.0, 0.0, 0.02], down)).phase == "release":
            released_at = t
            break
    assert released_at is not None and 0.24 <= released_at - t0 <= 0.3


def test_hand_strokes_are_minimum_jerk_and_a_clutch_cycle_releases_the_deadman():
    op = OPERATORS[1]
    body = OperatorBody(op.body, op.habit, draw_tracks(np.random.default_rng(1), op.habit, 5.0, 120.0, 0.3))
    style = HandStyle(motor_noise=0.0, motor_noise_floor_m=0.0)
    hand = HandController(body, style, np.random.default_rng(2), True)
    start = hand.wrist_m(0.0)
    hand.correct(0.0, np.array([0.0, 0.0, 0.05]))
    assert hand.busy(0.1)
    np.testing.assert_allclose(hand.wrist_m(5.0) - start, [0, 0, 0.05 * style.servo_gain], atol=1e-9)
    np.testing.assert_allclose(hand.moved_since_m(0.0), hand.wrist_m(5.0) - start, atol=1e-9)
    hand.correct(6.0, np.array([0.6, 0.0, -0.6]))  # toward the edge of the comfortable reach: goes to the edge
    assert hand.clutch_cycles == 0
    hand.wrist_m(20.0)
    hand.correct(20.0, np.array([0.6, 0.0, -0.6]))  # no room left that way: re-clutch
    assert hand.clutch_cycles == 1
    hand.wrist_m(20.2)
    assert not hand.engaged(20.2)
    hand.wrist_m(40.0)
    assert hand.engaged(40.0)
    hand.turn(41.0, np.array([0.0, 0.0, 0.2]))  # a wrist turn, minimum-jerk, within the comfortable range
    assert hand.busy(41.1)
    np.testing.assert_allclose(hand.turn_rotvec(45.0), [0, 0, 0.2 * style.servo_gain], atol=1e-9)
    hand.turn(46.0, np.array([0.0, 0.0, 5.0]))
    assert np.linalg.norm(hand.turn_rotvec(50.0)) == pytest.approx(style.max_turn_rad)


# -- schedule, table, CLI -------------------------------------------------------------------------------------


def test_plan_randomizes_each_session_and_pairs_seeds_across_retargeters():
    specs = plan_trials(["a", "b", "c"], OPERATORS, 5, seed=7)
    assert len(specs) == 30
    for op in OPERATORS:
        mine = [s for s in specs if s.operator == op]
        assert sorted(s.order_index for s in mine) == list(range(15))
        in_order = [s.retargeter for s in sorted(mine, key=lambda s: s.order_index)]
        assert in_order != sorted(in_order)  # shuffled, not blocked by model
        for k in range(5):
            assert len({s.seed for s in mine if s.trial_index == k}) == 1  # same luck for every model
    assert plan_trials(["a", "b", "c"], OPERATORS, 5, seed=7) == specs
    with pytest.raises(TrialError):
        plan_trials(["a"], OPERATORS, 0)


def _fake_run(
    name: str,
    op_index: int,
    k: int,
    outcome: str,
    time_s: float,
    metrics: TrialMetrics | None = None,
    phase: str = "done",
) -> TrialRun:
    spec = TrialSpec(name, OPERATORS[op_index], k, seed=k)
    metrics = metrics or TrialMetrics()
    result = TrialResult(outcome, "test", time_s, metrics, name, OPERATORS[op_index].name, k, k, (0.7, -0.3))  # type: ignore[arg-type]
    return TrialRun(spec, result, sim_s=time_s, wall_s=1.0, operator_phase=phase, clutch_cycles=0)


def test_wilson_interval_and_the_summary_keys():
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
    low, high = wilson_interval(6, 10)
    assert low == pytest.approx(0.3127, abs=1e-3) and high == pytest.approx(0.8318, abs=1e-3)
    held = TrialMetrics(grasps=1, time_to_first_grasp_s=10.0, min_box_distance_m=0.01, approach_tilt_deg=4.0)
    runs = [_fake_run("deep", 0, 0, "success", 40.0, held), _fake_run("deep", 1, 0, "success", 44.0, held)]
    far = TrialMetrics(min_box_distance_m=0.2)
    runs += [
        _fake_run("deep", 0, 1, "timeout", 60.0, far, "descend"),
        _fake_run("constant", 0, 0, "gave_up", 20.0, far, "reach"),
    ]
    summary = summarize(runs)
    deep = summary["deep"]
    assert deep["n_trials"] == 3 and deep["success_rate"] == pytest.approx(2 / 3)
    assert deep["mean_time_s"] == pytest.approx(42.0) and deep["std_time_s"] == pytest.approx(math.sqrt(8))
    assert deep["n_timeout"] == 1 and summary["constant"]["mean_time_s"] is None
    markdown = table_iv_markdown(runs)
    assert "| deep | 67 |" in markdown and "| 80 | 41 |" in markdown and "SIMULATED" in markdown
    # the metrics that explain it: where failures stood, how close and how tilted the gripper came
    assert deep["n_failed_in_phase_descend"] == 1 and summary["constant"]["n_failed_in_phase_reach"] == 1
    assert deep["n_with_a_grasp"] == 2 and deep["median_time_to_first_grasp_s"] == pytest.approx(10.0)
    assert deep["median_min_box_distance_m"] == pytest.approx(0.01) and deep["mean_approach_tilt_deg"] == 4.0
    assert summary["constant"]["mean_approach_tilt_deg"] is None
    assert "| deep | descend 1 | 1.0 | 4 | 2 / 3 | 10.0 |" in markdown


def test_trial_command_parses_comma_lists_and_rejects_bad_settings():
    cmd = TrialCommand(retargeters=("linear,svr-rbf", "deep"))
    assert cmd.retargeters == ("linear", "svr-rbf", "deep")
    for bad in ({"retargeters": ("a,a",)}, {"retargeters": (",",)}, {"workers": 0}, {"time_limit_s": -1.0}):
        with pytest.raises(TrialCommandError):
            TrialCommand(**bad)  # type: ignore[arg-type]
    with pytest.raises(TrialCommandError, match="choose from"):
        TrialCommand(retargeters=("no-such-model",), trials=1, operators=1).run()


# -- whole trials through the pipeline -------------------------------------------------------------------------


def test_a_short_recorded_trial_goes_through_the_whole_pipeline(tmp_path: Path):
    path = tmp_path / "trial.mcap"
    run = run_trial(TrialSpec("ik", OPERATORS[0], 0, seed=5, time_limit_s=1.5, record_path=path))
    assert run.result.outcome in ("timeout", "knocked_over", "success", "gave_up")
    assert run.sim_s == pytest.approx(run.result.time_s, abs=0.4)
    assert run.result.metrics.path_length_m > 0.0  # the operator moved the arm through the gate
    with DemoReader(path) as reader:
        events = [e.name for e in reader.events()]
        assert events[0] == "trial.reset" and events[-1] == "trial.outcome"
        frames = reader.operator_frames()
        assert len(frames) >= 100 and frames[0].right is not None
        assert reader.metadata().retargeter == "ik"


def test_a_trial_depends_only_on_its_spec_not_on_what_ran_before():
    """Repeated in one process (as a pool worker does), a trial must come out the same: with one world reset
    between trials this deep-model trial alternated between a timeout and a knock-over."""
    spec = TrialSpec("deep", OPERATORS[1], 3, seed=263159158, time_limit_s=8.0)
    rows = [run_trial(spec).result.to_row() for _ in range(3)]
    assert rows[0] == rows[1] == rows[2]


def test_the_cli_writes_results_and_table_iv(tmp_path: Path):
    out = tmp_path / "out"
    TrialCommand(
        retargeters=("constant",), operators=1, trials=1, out=out, workers=1, time_limit_s=1.0, progress=False
    ).run()
    document = json.loads((out / "results.json").read_text())
    constant = document["retargeters"]["constant"]
    assert constant["success_rate"] == 0.0 and constant["n_trials"] == 1 and constant["mean_time_s"] is None
    assert {"success_rate_ci95_low", "std_time_s", "n_timeout"} <= set(constant)
    assert document["trials"][0]["outcome"] in ("timeout", "gave_up") and "speedup_over_real_time" in document
    assert "SYNTHETIC" in document["note"] and (out / "table_iv.md").read_text().startswith("# Table IV")


@pytest.mark.slow
def test_two_spawned_workers_run_trials_in_parallel():
    specs = plan_trials(["constant"], OPERATORS, 1, time_limit_s=2.0)
    runs = run_trials(specs, "process", workers=2)
    assert [r.spec for r in runs] == specs
    assert all(r.result.outcome == "timeout" for r in runs)


@pytest.mark.slow
def test_a_constant_pose_never_succeeds():
    runs = run_trials(plan_trials(["constant"], OPERATORS, 2, seed=11), "process", workers=2)
    assert not any(r.result.success for r in runs)
    assert all(r.result.metrics.grasps == 0 for r in runs)


@pytest.mark.slow
def test_the_ik_baseline_completes_trials():
    runs = run_trials(plan_trials(["ik"], OPERATORS, 5, seed=0), "process", workers=2)  # the CLI's protocol
    wins = [r for r in runs if r.result.success]
    assert wins, [(r.result.outcome, r.result.reason) for r in runs]
    assert all(r.result.time_s < 60.0 and r.result.metrics.grasps >= 1 for r in wins)


@pytest.mark.slow
def test_the_trainers_own_mapping_beats_the_learned_absolute_maps():
    """The runner measures, it does not decide: the exact correspondence must come out ahead of the models
    that learned it from noisy demonstrations (the shipped defaults; svr-rbf is left out here because it is
    fitted on first use). The clutched ``ik`` baseline is not in this comparison: it is a different interface
    (relative motion, the gripper's orientation kept), and it is faster; the trials' note says why."""
    runs = run_trials(plan_trials(["trainer", "linear", "deep"], OPERATORS, 2, seed=0), "process", workers=2)
    wins = {
        n: [r.result.time_s for r in runs if r.spec.retargeter == n and r.result.success]
        for n in ("trainer", "linear", "deep")
    }
    assert wins["trainer"], [(r.result.outcome, r.result.reason) for r in runs if r.spec.retargeter == "trainer"]
    for learned in ("linear", "deep"):
        assert len(wins[learned]) <= len(wins["trainer"])
        assert not wins[learned] or np.mean(wins["trainer"]) < np.mean(wins[learned])


def test_write_outputs_is_json_clean(tmp_path: Path):
    runs = [_fake_run("ik", 0, 0, "success", 12.0)]
    write_outputs(tmp_path, runs, {"k": 1}, wall_s=2.0)
    document = json.loads((tmp_path / "results.json").read_text())
    assert document["speedup_over_real_time"] == pytest.approx(6.0)
    assert document["trials"][0]["min_box_distance_m"] is None  # infinity is not JSON: None
