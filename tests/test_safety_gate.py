"""The safety gate: every way bad input is refused, every clamp, the e-stop latch, and a property test that
whatever comes in, what goes out is finite and within limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from teleop_studio.control.safety_gate import GateConfig, SafetyGate
from teleop_studio.robot import load_baxter
from teleop_studio.types import ArmState, ControllerInput, OperatorFrame, Pose

DT = 1.0 / 120.0
SPEC = load_baxter().arm("right")
HEAD = Pose(np.array([0.0, 0.0, 1.6]), np.array([1.0, 0.0, 0.0, 0.0]))


def frame(seq: int, t_s: float, pos=(0.4, -0.2, 1.2), quat=(1.0, 0.0, 0.0, 0.0), squeeze=1.0, head=HEAD):
    ctrl = ControllerInput(Pose(np.array(pos, dtype=float), np.array(quat, dtype=float)), trigger=0.0, squeeze=squeeze)
    return OperatorFrame(t_s=t_s, sequence=seq, source="scripted", head=head, right=ctrl)


def arm_state(q=None) -> ArmState:
    q = SPEC.neutral_rad if q is None else np.asarray(q, dtype=float)
    return ArmState(q, np.zeros(7), np.eye(4), 0.02, False, None)


@pytest.fixture
def gate() -> SafetyGate:
    return SafetyGate(GateConfig(control_period_s=DT))


def admit_right(gate: SafetyGate, f: OperatorFrame | None, now: float):
    return gate.admit(f, now)["right"]


def test_good_frame_is_admitted(gate):
    v = admit_right(gate, frame(0, 0.0), 0.0)
    assert v.status == "active", v.reason


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"pos": (np.nan, 0.0, 1.0)}, "not finite"),
        ({"pos": (np.inf, 0.0, 1.0)}, "not finite"),
        ({"quat": (1.0, 0.1, 0.0, 0.0)}, "not unit length"),
    ],
)
def test_implausible_samples_are_rejected_and_the_arm_holds(gate, kwargs, words):
    assert admit_right(gate, frame(0, 0.0), 0.0).admitted
    v = admit_right(gate, frame(1, DT, **kwargs), DT)
    assert v.status == "hold_rejected" and words in v.reason
    d = gate.decide("right", v, arm_state(), DT, SPEC.upper_rad + 1.0, True)
    np.testing.assert_allclose(d.command.q_target_rad, SPEC.neutral_rad)  # proposal ignored, arm holds
    assert d.counters.rejected_samples == 1


def test_non_finite_head_holds_both_arms(gate):
    bad_head = Pose(np.array([0.0, np.nan, 1.6]), np.array([1.0, 0, 0, 0]))
    v = admit_right(gate, frame(0, 0.0, head=bad_head), 0.0)
    assert v.status == "hold_rejected" and "head" in v.reason


def test_six_centimetre_jump_is_rejected(gate):
    assert admit_right(gate, frame(0, 0.0), 0.0).admitted
    v = admit_right(gate, frame(1, DT, pos=(0.46, -0.2, 1.2)), DT)
    assert v.status == "hold_rejected" and "jumped 6.0 cm" in v.reason


def test_forty_degree_jump_is_rejected(gate):
    assert admit_right(gate, frame(0, 0.0), 0.0).admitted
    half = math.radians(40.0) / 2
    v = admit_right(gate, frame(1, DT, quat=(math.cos(half), 0.0, 0.0, math.sin(half))), DT)
    assert v.status == "hold_rejected" and "rotated 40 deg" in v.reason


def test_small_motion_is_not_a_jump(gate):
    assert admit_right(gate, frame(0, 0.0), 0.0).admitted
    assert admit_right(gate, frame(1, DT, pos=(0.44, -0.2, 1.2)), DT).admitted


def test_glitch_recovers_after_it_passes(gate):
    admit_right(gate, frame(0, 0.0), 0.0)
    assert not admit_right(gate, frame(1, DT, pos=(1.4, -0.2, 1.2)), DT).admitted
    assert not admit_right(gate, frame(2, 2 * DT), 2 * DT).admitted  # coming back is a jump too
    assert admit_right(gate, frame(3, 3 * DT), 3 * DT).admitted


def test_deadman_released_holds(gate):
    v = admit_right(gate, frame(0, 0.0, squeeze=0.2), 0.0)
    assert v.status == "hold_deadman" and "deadman" in v.reason
    d = gate.decide("right", v, arm_state(), 0.0, SPEC.neutral_rad + 0.1, False)
    np.testing.assert_allclose(d.command.q_target_rad, SPEC.neutral_rad)


def test_stale_stream_holds_and_says_so(gate):
    v = admit_right(gate, frame(0, 0.0), 0.251)
    assert v.status == "hold_stale" and "stale" in v.reason and "251 ms" in v.reason
    assert admit_right(gate, frame(0, 0.0), 0.2).admitted


def test_no_input_holds(gate):
    assert admit_right(gate, None, 0.0).status == "hold_no_input"
    only_left = OperatorFrame(t_s=0.0, sequence=0, source="scripted", head=HEAD)
    assert admit_right(gate, only_left, 0.0).status == "hold_no_input"


def test_target_outside_limits_is_clamped(gate):
    q_start = np.clip(SPEC.upper_rad - 1e-3, SPEC.lower_rad, SPEC.upper_rad)
    v = admit_right(gate, frame(0, 0.0), 0.0)
    d = gate.decide("right", v, arm_state(q_start), 0.0, SPEC.upper_rad + 0.5, False)
    np.testing.assert_allclose(d.command.q_target_rad, SPEC.upper_rad)
    assert d.counters.position_clamps == 1 and "joint limits" in d.reason


def test_big_step_is_clamped_to_velocity_limit_times_dt(gate):
    v = admit_right(gate, frame(0, 0.0), 0.0)
    gate.decide("right", v, arm_state(), 0.0, SPEC.neutral_rad, False)
    d = gate.decide("right", v, arm_state(), DT, SPEC.neutral_rad + 0.5, False)
    step = d.command.q_target_rad - SPEC.neutral_rad
    np.testing.assert_allclose(step, SPEC.velocity_limit_rad_s * DT, rtol=1e-9)
    assert d.counters.velocity_clamps == 1


def test_hold_keeps_the_last_command_not_the_measurement(gate):
    v = admit_right(gate, frame(0, 0.0), 0.0)
    target = SPEC.neutral_rad + 0.005
    gate.decide("right", v, arm_state(), DT, target, False)
    drooped = arm_state(SPEC.neutral_rad - 0.02)
    d = gate.decide("right", admit_right(gate, frame(1, DT, squeeze=0.0), DT), drooped, 2 * DT)
    np.testing.assert_allclose(d.command.q_target_rad, target)


def test_estop_latches_until_reset(gate):
    gate.estop("test button")
    for i in range(5):
        v = admit_right(gate, frame(i, i * DT), i * DT)
        assert v.status == "estop" and "test button" in v.reason
        d = gate.decide("right", v, arm_state(), i * DT, SPEC.neutral_rad + 0.01, True)
        np.testing.assert_allclose(d.command.q_target_rad, SPEC.neutral_rad)
    gate.reset_estop()
    assert admit_right(gate, frame(10, 10 * DT), 10 * DT).admitted


def test_a_pause_holds_every_arm_until_resumed_and_is_not_an_estop(gate):
    gate.pause("countdown")
    for i in range(3):
        v = admit_right(gate, frame(i, i * DT), i * DT)  # deadman held, a good sample: still held
        assert v.status == "hold_paused" and v.reason == "countdown" and not v.admitted
        d = gate.decide("right", v, arm_state(), i * DT, SPEC.upper_rad, True)
        np.testing.assert_allclose(d.command.q_target_rad, SPEC.neutral_rad)
    assert gate.paused and not gate.estopped
    gate.resume()
    assert admit_right(gate, frame(10, 10 * DT), 10 * DT).admitted


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match="stale_after_s"):
        GateConfig(stale_after_s=-1.0)


garbage = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-10, 10))


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    pos=st.lists(garbage, min_size=3, max_size=3),
    quat=st.lists(garbage, min_size=4, max_size=4),
    squeeze=garbage,
    proposal=st.lists(garbage, min_size=7, max_size=7),
    measured=st.lists(garbage, min_size=7, max_size=7),
    t_s=garbage,
    steps=st.integers(1, 3),
)
def test_any_input_gives_a_finite_command_within_limits(pos, quat, squeeze, proposal, measured, t_s, steps):
    gate = SafetyGate(GateConfig(control_period_s=DT))
    for i in range(steps):
        f = frame(i, t_s, pos=pos, quat=quat, squeeze=squeeze)
        v = gate.admit(f, 0.0)["right"]
        d = gate.decide("right", v, arm_state(measured), i * DT, np.array(proposal), bool(i % 2))
        q = d.command.q_target_rad
        assert q.shape == (7,) and np.isfinite(q).all()
        assert (q >= SPEC.lower_rad).all() and (q <= SPEC.upper_rad).all()
        assert isinstance(d.command.gripper_closed, bool)


def test_estop_holds_where_the_arm_is_not_where_it_was_told_to_go(gate):
    v = admit_right(gate, frame(0, 0.0), 0.0)
    gate.decide("right", v, arm_state(), 0.0, SPEC.neutral_rad + 0.01, False)  # a command ahead of the arm
    measured = SPEC.neutral_rad + 0.004  # the arm lags its target
    gate.estop("test")
    v = admit_right(gate, frame(1, DT), DT)
    d = gate.decide("right", v, arm_state(measured), DT, SPEC.upper_rad, False)
    assert d.status == "estop"
    np.testing.assert_allclose(d.command.q_target_rad, measured)


def test_forgetting_commands_also_forgets_the_gripper(gate):
    v = admit_right(gate, frame(0, 0.0), 0.0)
    assert gate.decide("right", v, arm_state(), 0.0, SPEC.neutral_rad, True).command.gripper_closed
    gate.forget_command()  # a scene reset opened the grippers
    v = admit_right(gate, frame(1, DT, squeeze=0.0), DT)
    assert not gate.decide("right", v, arm_state(), DT).command.gripper_closed
