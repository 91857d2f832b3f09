"""The correspondence evaluation: its metrics on hand-made inputs, clear errors for bad data, and (slow) the
whole ``teleop-studio evaluate correspondence`` command on a few short synthetic demonstrators."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from teleop_studio.cli import main
from teleop_studio.data.recording import DemoWriter, RecordingMetadata
from teleop_studio.data.synthetic_correspondence import CorrespondenceData, generate_correspondence
from teleop_studio.data.synthetic_mcap import write_dataset_mcap
from teleop_studio.errors import TeleopError
from teleop_studio.evaluation import (
    ALL_KINDS,
    EvaluateCorrespondenceCommand,
    EvaluationError,
    align_quat_signs,
    component_cosines,
    continuous_quats,
    end_effector_poses,
    joint_rmse_rad,
    mean_distance_m,
    per_sample_error_rad,
)
from teleop_studio.robot.description import ARM_SIDES, load_baxter
from teleop_studio.robot.kinematics import arm_kinematics
from teleop_studio.types import ArmState, RobotState

SHORT_S = (5.0, 6.0)


def _random_joints(side: str, n: int, seed: int) -> np.ndarray:
    arm = load_baxter().arm(side)  # type: ignore[arg-type]
    lower, upper = np.asarray(arm.lower_rad), np.asarray(arm.upper_rad)
    return np.random.default_rng(seed).uniform(lower, upper, size=(n, 7))  # (n, 7)


def _random_quats_wxyz(n: int, seed: int) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)  # (n, 4)


# -- metrics ----------------------------------------------------------------------------------------------------


def test_kinds_are_the_models_kinds_in_table_order() -> None:
    from teleop_studio.models.correspondence import MODEL_KINDS

    assert ALL_KINDS == MODEL_KINDS


def test_rmse_of_a_known_offset() -> None:
    truth = np.zeros((10, 7))
    pred = truth.copy()
    pred[:, 0] = 0.7  # one joint off by 0.7 rad: RMSE over 7 joints is 0.7 / sqrt(7)
    assert joint_rmse_rad(pred, truth) == pytest.approx(0.7 / math.sqrt(7))
    np.testing.assert_allclose(per_sample_error_rad(pred, truth), np.full(10, 0.7 / math.sqrt(7)))
    assert joint_rmse_rad(truth + 0.1, truth) == pytest.approx(0.1)


@pytest.mark.parametrize("side", ["left", "right"])
def test_end_effector_metrics_are_perfect_when_prediction_is_truth(side: str) -> None:
    q = _random_joints(side, 50, seed=1)
    position_m, quat_wxyz = end_effector_poses(side, q)
    assert position_m.shape == (50, 3) and quat_wxyz.shape == (50, 4)
    np.testing.assert_allclose(position_m, arm_kinematics(side).forward(q)[:, :3, 3])  # type: ignore[arg-type]
    np.testing.assert_allclose(np.linalg.norm(quat_wxyz, axis=1), 1.0, atol=1e-12)
    assert mean_distance_m(position_m, position_m) == 0.0
    assert component_cosines(quat_wxyz, quat_wxyz) == pytest.approx({"x": 1.0, "y": 1.0, "z": 1.0, "w": 1.0})
    other_position_m, _ = end_effector_poses(side, _random_joints(side, 50, seed=2))
    assert mean_distance_m(other_position_m, position_m) > 0.05


def test_distance_of_a_known_shift() -> None:
    p = np.random.default_rng(0).normal(size=(20, 3))
    assert mean_distance_m(p + np.array([0.3, 0.4, 0.0]), p) == pytest.approx(0.5)


def test_cosines_align_the_predicted_sign_to_the_truth() -> None:
    truth = _random_quats_wxyz(200, seed=3)
    flipped = truth * np.where(np.arange(200) % 3 == 0, -1.0, 1.0)[:, None]  # same rotations, mixed signs
    np.testing.assert_allclose(align_quat_signs(flipped, truth), truth)
    assert component_cosines(flipped, truth) == pytest.approx({"x": 1.0, "y": 1.0, "z": 1.0, "w": 1.0})
    assert component_cosines(-truth, truth) == pytest.approx({"x": 1.0, "y": 1.0, "z": 1.0, "w": 1.0})
    raw = np.sum(flipped * truth, axis=0) / (np.linalg.norm(flipped, axis=0) * np.linalg.norm(truth, axis=0))
    assert (raw < 0.9).all()  # without the alignment the same prediction would score far from 1


def test_cosines_are_per_component_series() -> None:
    truth = np.tile([0.5, 0.5, 0.5, 0.5], (4, 1))  # wxyz
    pred = truth.copy()
    pred[:, 1] = [0.5, -0.5, 0.5, -0.5]  # x component: half the samples opposite
    cos = component_cosines(pred, truth)
    assert cos["x"] == pytest.approx(0.0) and cos["y"] == cos["z"] == cos["w"] == pytest.approx(1.0)


def test_continuous_quats_undo_sign_jumps() -> None:
    t = np.linspace(0, math.pi, 50)
    smooth = np.stack([np.cos(t), np.sin(t), np.zeros_like(t), np.zeros_like(t)], axis=1)  # w crosses zero
    canonical = np.where(smooth[:, :1] < 0, -smooth, smooth)  # what FK gives: w >= 0, so x jumps sign
    np.testing.assert_allclose(continuous_quats(canonical), smooth)


# -- configuration and data errors --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"workers": 0}, "--workers"),
        ({"kinds": ("linear", "linear")}, "each model once"),
        ({"kinds": ()}, "each model once"),
        ({"max_epochs": 0}, "--max-epochs"),
        ({"arms": ()}, "--arms"),
    ],
)
def test_bad_configuration_is_rejected(kwargs: dict, match: str) -> None:
    with pytest.raises(EvaluationError, match=match):
        EvaluateCorrespondenceCommand(data=Path("x"), **kwargs)


@pytest.fixture(scope="module")
def three() -> CorrespondenceData:
    return generate_correspondence(n_demonstrators=3, seed=5, right_duration_s=SHORT_S, left_duration_s=SHORT_S)


def _evaluate(data: Path, out: Path, *extra: str) -> None:
    main(["evaluate", "correspondence", "--data", str(data), "--out", str(out), "--workers", "1", *extra])


def _expect_cli_error(capsys, data: Path, out: Path, *needles: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit) as exc:
        _evaluate(data, out, "--kinds", "linear", "--no-progress")
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "teleop-studio: error:" in err and all(n in err for n in needles), err
    assert not (out / "results.json").exists()


def test_a_single_demonstrator_is_a_clear_error(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    one = generate_correspondence(n_demonstrators=1, seed=5, right_duration_s=SHORT_S, left_duration_s=SHORT_S)
    write_dataset_mcap(one, tmp_path / "data")
    _expect_cli_error(capsys, tmp_path / "data", tmp_path / "out", "1 left-arm demonstrator", "at least 3")


def test_an_empty_or_missing_directory_is_a_clear_error(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    _expect_cli_error(capsys, tmp_path / "nowhere", tmp_path / "out", "is not a directory")
    (tmp_path / "empty").mkdir()
    _expect_cli_error(capsys, tmp_path / "empty", tmp_path / "out", "no .mcap sessions", "synth correspondence")


def test_a_session_with_nans_is_named(three: CorrespondenceData, tmp_path: Path) -> None:
    data = copy.deepcopy(three)
    data.demonstrators[1].sessions["right"].right_controller[7, 0] = np.nan
    write_dataset_mcap(data, tmp_path / "data")
    with pytest.raises(TeleopError, match=r"demonstrator_01 \(right arm\): right_controller has 1 non-finite rows"):
        EvaluateCorrespondenceCommand(data=tmp_path / "data", out=tmp_path / "out", workers=1).run()


def _write_states_only(path: Path, side: str) -> None:
    """A session with robot joint states and no operator streams (the operator never connected)."""
    description = load_baxter()
    metadata = RecordingMetadata(
        scene="correspondence_synthetic",
        retargeter="trainer",
        operator_id="demonstrator_09",
        params={"moved_arm": side, "synthetic": "true"},
    )
    names = {s: description.arm(s).joint_names for s in ARM_SIDES}
    with DemoWriter(path, metadata, names) as writer:
        for i in range(20):
            arms = {}
            for s in ARM_SIDES:
                q = description.arm(s).neutral_rad
                arms[s] = ArmState(q, np.zeros(7), arm_kinematics(s).forward(q), 0.02, False, None)
            writer.write_robot_state(RobotState(sim_time_s=i / 40, arms=arms), 1.0 + i / 40)  # type: ignore[arg-type]


def test_a_session_without_operator_streams_is_named(three: CorrespondenceData, tmp_path: Path) -> None:
    write_dataset_mcap(three, tmp_path / "data")
    _write_states_only(tmp_path / "data" / "demonstrator_09_right.mcap", "right")
    with pytest.raises(TeleopError, match=r"demonstrator_09_right.mcap: no operator frames"):
        EvaluateCorrespondenceCommand(data=tmp_path / "data", out=tmp_path / "out", workers=1).run()


def test_an_unknown_held_out_lists_the_choices(three: CorrespondenceData, tmp_path: Path) -> None:
    write_dataset_mcap(three, tmp_path / "data")
    with pytest.raises(TeleopError, match=r"--held-out 'nobody'.*demonstrator_00"):
        EvaluateCorrespondenceCommand(data=tmp_path / "data", out=tmp_path / "o", held_out="nobody", workers=1).run()


# -- end to end ---------------------------------------------------------------------------------------------------

TIMING_KEYS = ("evaluation_s", "_fit_s")


@pytest.mark.slow
def test_evaluate_correspondence_end_to_end(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    data = generate_correspondence(n_demonstrators=4, seed=2, right_duration_s=(6, 7), left_duration_s=(6, 7))
    write_dataset_mcap(data, tmp_path / "data")
    kinds = ["linear", "svr-rbf", "deep"]
    args = ["--kinds", *kinds, "--max-epochs", "10", "--trajectory-poses", "150", "--no-progress"]
    evaluate = ["evaluate", "correspondence", "--data", str(tmp_path / "data")]
    main([*evaluate, "--out", str(tmp_path / "a"), *args])
    printed = capsys.readouterr().out
    results = json.loads((tmp_path / "a" / "results.json").read_text())

    assert results["synthetic"] is True and results["held_out"] == "demonstrator_03" and results["n_folds"] == 3
    assert results["deep_max_epochs"] == 10 and results["kernel_train_samples"] > 0
    for side in ("left", "right"):
        for kind in kinds:
            for key in ("rmse_rad", "ee_distance_m", "cosine_qx", "cosine_qy", "cosine_qz", "cosine_qw"):
                value = results[f"{kind}_{side}_{key}"]
                assert isinstance(value, float) and math.isfinite(value), (kind, side, key, value)
            assert len(results[f"{kind}_{side}_fold_rmse_rad"]) == 3
        assert results[f"deep_{side}_epochs"] <= 10 and isinstance(results[f"deep_{side}_converged"], bool)
        assert 0.0 <= results[f"linear_vs_poly2_{side}_p_value"] <= 1.0
        assert results[f"{side}_trajectory_poses"] == 150
        assert (tmp_path / "a" / f"figure4_{side}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert results["seed_deep_right_rmse_rad"] == 0.0659 and results["seed_svr-rbf_ee_distance_m"] == 0.2173
    for name in ("table_i.md", "table_ii.md", "table_iii.md", "significance.md"):
        assert (tmp_path / "a" / name).read_text().startswith("Data: SYNTHETIC")
    assert "Data: SYNTHETIC" in printed and "| Deep Network |" in printed and "0.0735" in printed

    # same data and arguments, in this process instead of two workers: the same numbers
    main([*evaluate, "--out", str(tmp_path / "b"), *args, "--workers", "1"])
    again = json.loads((tmp_path / "b" / "results.json").read_text())
    differing = [k for k in results if results[k] != again[k] and not k.endswith(TIMING_KEYS) and k != "workers"]
    assert not differing, differing


def test_coverage_counts_the_tips_near_each_trial_point():
    from teleop_studio.evaluation.coverage import coverage, trial_points_world

    points = trial_points_world()
    far = points["a_hover"] + np.array([0.0, 0.0, 0.5])  # half a metre above A: near nothing
    tips = np.stack([points["a_hover"], points["a_hover"] + [0.07, 0.0, 0.0], far, far])  # (4, 3)
    result = coverage(tips)
    assert result["n_samples"] == 4
    assert result["share_within_5cm_of_a_hover"] == 0.25 and result["share_within_10cm_of_a_hover"] == 0.5
    assert result["share_within_10cm_of_b_release"] == 0.0
    assert result["share_within_10cm_of_a_grasp"] == 0.25  # 8 cm above it; the other is 10.6 cm away
    assert 0.0 < result["tip_height_above_table_p5_m"] < result["tip_height_above_table_p95_m"]
