"""The correspondence models: the contract every retargeter keeps, the fused deep path, files, and bad data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from teleop_studio.control.safety_gate import InputVerdict, SafetyGate
from teleop_studio.data.dataset import from_generated
from teleop_studio.data.synthetic_correspondence import generate_correspondence
from teleop_studio.models.correspondence import (
    FEATURE_NAMES,
    MODEL_KINDS,
    CorrespondenceRetargeter,
    ModelError,
    frame_features,
    load_regressor,
    make_regressor,
)
from teleop_studio.models.correspondence.deep import DeepConfig, DeepRegressor, converged
from teleop_studio.models.correspondence.features import features_from_poses
from teleop_studio.models.correspondence.zoo import DEFAULT_MODEL_DIR
from teleop_studio.models.registry import CORRESPONDENCE_KINDS, RETARGETERS, make_retargeter
from teleop_studio.models.retargeter import Retargeter, RetargetError
from teleop_studio.robot import arm_kinematics, load_baxter
from teleop_studio.types import ArmState, ControllerInput, OperatorFrame, Pose

SIDES = ("right", "left")


@pytest.fixture(scope="module")
def data():
    small = generate_correspondence(
        n_demonstrators=2, seed=3, right_duration_s=(12.0, 12.0), left_duration_s=(12.0, 12.0)
    )
    return {side: from_generated(small, side) for side in SIDES}


def _training(data, side):
    return np.concatenate([d.inputs for d in data[side]]), np.concatenate([d.targets_rad for d in data[side]])


def _fitted(kind: str, data) -> CorrespondenceRetargeter:
    models = {}
    for side in SIDES:
        inputs, targets = _training(data, side)
        model = DeepRegressor(side, config=DeepConfig(max_epochs=3)) if kind == "deep" else make_regressor(kind, side)
        models[side] = model.fit(inputs, targets)
    return CorrespondenceRetargeter(models, name=kind)


@pytest.fixture(scope="module")
def fitted(data) -> dict[str, Retargeter]:
    """Every registered retargeter, the learned ones fitted on a small synthetic set (the defaults are
    checked separately: building the kernel defaults takes a minute)."""
    out: dict[str, Retargeter] = {"ik": make_retargeter("ik")}
    out.update({kind: _fitted(kind, data) for kind in CORRESPONDENCE_KINDS})
    return out


def _frame(seq: int, headset: np.ndarray, left: np.ndarray, right: np.ndarray, trigger: float = 0.0) -> OperatorFrame:
    def pose(row):
        return Pose(np.array(row[:3]), np.array(row[3:]))

    return OperatorFrame(
        t_s=seq / 40, sequence=seq, source="scripted", head=pose(headset),
        left=ControllerInput(pose(left), trigger, 1.0), right=ControllerInput(pose(right), trigger, 1.0),
    )  # fmt: skip


def _session_frames(n: int = 40) -> list[OperatorFrame]:
    other = generate_correspondence(n_demonstrators=1, seed=11, right_duration_s=(8.0, 8.0), left_duration_s=(8.0, 8.0))
    s = other.demonstrators[0].sessions["right"]
    step = len(s.t_s) // n
    return [_frame(i, s.headset[i * step], s.left_controller[i * step], s.right_controller[i * step]) for i in range(n)]


def _arm(side: str) -> ArmState:
    q = load_baxter().arm(side).neutral_rad
    return ArmState(q, np.zeros(7), arm_kinematics(side).forward(q), 0.02, False, None)


def test_every_registered_retargeter_is_under_contract(fitted):
    assert set(fitted) == set(RETARGETERS)
    assert set(CORRESPONDENCE_KINDS) == set(MODEL_KINDS)


@pytest.mark.parametrize("name", sorted(RETARGETERS))
@pytest.mark.parametrize("side", SIDES)
def test_contract_finite_shaped_safe_and_deterministic(fitted, name, side):
    retargeter = fitted[name]
    spec = load_baxter().arm(side)
    gate = SafetyGate()
    frames = _session_frames()
    outputs = []
    for i, frame in enumerate(frames):
        out = retargeter.retarget(frame, side, _arm(side))
        assert out.side == side and out.q_target_rad.shape == (7,) and np.isfinite(out.q_target_rad).all(), name
        decision = gate.decide(
            side, InputVerdict("active", "operator input ok"), _arm(side), i / 40, out.q_target_rad, False
        )
        q = decision.command.q_target_rad
        assert np.all(q >= spec.lower_rad) and np.all(q <= spec.upper_rad), name
        outputs.append(out.q_target_rad.copy())
    retargeter.reset()
    again = [retargeter.retarget(frame, side, _arm(side)).q_target_rad for frame in frames]
    np.testing.assert_array_equal(np.array(outputs), np.array(again))


@pytest.mark.parametrize("kind", CORRESPONDENCE_KINDS)
def test_save_load_round_trip_gives_identical_predictions(fitted, kind, tmp_path: Path):
    retargeter = fitted[kind]
    assert isinstance(retargeter, CorrespondenceRetargeter)
    frames = _session_frames(10)
    x = np.array([frame_features(f) for f in frames])
    for side, model in retargeter.models.items():
        path = model.save(tmp_path / f"{kind}_{side}{'.pt' if kind == 'deep' else '.joblib'}")
        loaded = load_regressor(path)
        assert loaded.kind == kind and loaded.side == side and repr(loaded.fit_info) == repr(model.fit_info)  # nan-safe
        np.testing.assert_array_equal(loaded.predict_batch(x), model.predict_batch(x))
        np.testing.assert_array_equal(loaded.predict(x[0]), model.predict(x[0]))
    from_dir = CorrespondenceRetargeter.from_files(kind, tmp_path)
    out = from_dir.retarget(frames[0], "right", _arm("right"))
    np.testing.assert_array_equal(out.q_target_rad, retargeter.retarget(frames[0], "right", _arm("right")).q_target_rad)


def test_the_shipped_defaults_load_and_predict_in_range():
    for kind in ("linear", "deep"):
        for side in SIDES:
            assert (DEFAULT_MODEL_DIR / f"{kind}_{side}{'.pt' if kind == 'deep' else '.joblib'}").is_file()
        retargeter = make_retargeter(kind)
        for frame in _session_frames(5):
            q = retargeter.retarget(frame, "right", _arm("right")).q_target_rad
            assert np.isfinite(q).all() and np.abs(q).max() < 4.0
    deep = make_retargeter("deep")
    assert isinstance(deep, CorrespondenceRetargeter)
    info = deep.models["right"].fit_info
    assert info is not None and info.n_samples > 40_000  # fitted on all 11 default demonstrators


def test_deep_network_is_the_seeds_architecture_and_the_numpy_path_matches_torch(data):
    inputs, targets = _training(data, "right")
    model = DeepRegressor("right", config=DeepConfig(max_epochs=3)).fit(inputs, targets)
    layers = [type(m).__name__ for m in model.network]
    assert layers == ["Linear", "ReLU"] + ["Linear", "Sigmoid"] * 5 + ["Linear"]
    widths = [(m.in_features, m.out_features) for m in model.network if hasattr(m, "in_features")]
    assert widths == [(14, 64)] + [(64, 64)] * 5 + [(64, 7)]
    np.testing.assert_allclose(model.predict_batch(inputs[:500]), model.torch_predict_batch(inputs[:500]), atol=1e-5)


def test_deep_training_stops_on_the_seeds_rule_and_is_seeded(data):
    assert converged([1.0] * 5 + [0.5] + [0.50005] * 10, window=10, tol=1e-4)
    assert not converged([1.0] * 5 + [0.5] * 10 + [0.4], window=10, tol=1e-4)
    inputs, targets = _training(data, "left")
    a = DeepRegressor("left", seed=1, config=DeepConfig(max_epochs=2)).fit(inputs, targets)
    b = DeepRegressor("left", seed=1, config=DeepConfig(max_epochs=2)).fit(inputs, targets)
    np.testing.assert_array_equal(a.predict_batch(inputs[:20]), b.predict_batch(inputs[:20]))
    assert a.fit_info is not None and a.fit_info.epochs == 2 and not a.fit_info.converged


def test_features_are_the_datasets_features_with_one_quaternion_hemisphere(data):
    frames = _session_frames(5)
    rows = np.array([frame_features(f) for f in frames])
    poses = [np.array([np.concatenate([getattr(f, k).position_m, getattr(f, k).quat_wxyz]) for f in frames])
             for k in ("head",)]  # fmt: skip
    left = np.array([np.concatenate([f.left.grip.position_m, f.left.grip.quat_wxyz]) for f in frames])
    right = np.array([np.concatenate([f.right.grip.position_m, f.right.grip.quat_wxyz]) for f in frames])
    np.testing.assert_allclose(rows, features_from_poses(poses[0], left, right))
    flipped = frames[0].right.grip
    f = _frame(0, np.concatenate([frames[0].head.position_m, frames[0].head.quat_wxyz]),
               left[0], np.concatenate([flipped.position_m, -flipped.quat_wxyz]))  # fmt: skip
    np.testing.assert_allclose(frame_features(f), rows[0])  # q and -q: one input
    assert len(FEATURE_NAMES) == 14


def test_bad_training_data_is_refused_with_the_reason(data):
    inputs, targets = _training(data, "right")
    bad = inputs.copy()
    bad[7, 3] = np.nan
    with pytest.raises(ModelError, match=r"1 inputs rows are non-finite \(first at row 7\)"):
        make_regressor("linear", "right").fit(bad, targets)
    with pytest.raises(ModelError, match="only 10 training samples"):
        make_regressor("svr-rbf", "right").fit(inputs[:10], targets[:10])
    with pytest.raises(ModelError, match=r"expected \(N, 14\)"):
        make_regressor("deep", "right").fit(inputs[:, :7], targets)
    with pytest.raises(ModelError, match="not fitted"):
        make_regressor("krr-rbf", "left").predict(inputs[0])
    with pytest.raises(ModelError, match="unknown correspondence model"):
        make_regressor("mlp", "left")


def test_bad_files_and_mismatched_models_are_refused(data, tmp_path: Path):
    broken = tmp_path / "deep_right.pt"
    broken.write_bytes(b"not a model")
    with pytest.raises(ModelError, match="not a readable model file"):
        load_regressor(broken)
    with pytest.raises(ModelError, match="no model file"):
        load_regressor(tmp_path / "linear_left.joblib")
    inputs, targets = _training(data, "left")
    left = make_regressor("linear", "left").fit(inputs, targets)
    with pytest.raises(RetargetError, match="trained for the left arm"):
        CorrespondenceRetargeter({"right": left})
    only_left = CorrespondenceRetargeter({"left": left})
    with pytest.raises(RetargetError, match="no model for the right arm"):
        only_left.retarget(_session_frames(1)[0], "right", _arm("right"))
    with pytest.raises(ModelError, match="non-finite"):
        left.predict(np.full(14, np.nan))


def test_a_missing_or_rejected_other_hand_holds_the_arm_instead_of_stopping_the_robot(fitted):
    from teleop_studio.control.loop import ControlLoop, LoopConfig
    from teleop_studio.operators.recorded import RecordedFramesSource
    from teleop_studio.sim.world import SimWorld

    frames = _session_frames(20)
    one_handed = [OperatorFrame(f.t_s, f.sequence, f.source, f.head, left=None, right=f.right) for f in frames]
    clock = [0.0]
    with SimWorld("pick_and_place") as world:
        source = RecordedFramesSource(one_handed, clock=lambda: clock[0])
        loop = ControlLoop(world, source, fitted["linear"], LoopConfig(rate_hz=120.0), clock=lambda: clock[0])
        for tick in range(60):
            clock[0] = tick / 120
            status = loop.tick()
        assert not status.estop, status.arms["right"].reason
        assert status.arms["right"].status == "hold_no_input"
        assert "left controller" in status.arms["right"].reason
    gate = SafetyGate()
    nan_left = frames[0]
    bad = ControllerInput(Pose(np.full(3, np.nan), nan_left.left.grip.quat_wxyz), 0.0, 0.0)
    frame = OperatorFrame(nan_left.t_s, 0, "scripted", nan_left.head, left=bad, right=nan_left.right)
    verdict = gate.admit(frame, frame.t_s, {"right": ("head", "left", "right")})["right"]
    assert verdict.status == "hold_rejected" and "left" in verdict.reason
    assert gate.admit(frame, frame.t_s)["right"].status == "active"  # the IK baseline does not read the left hand
