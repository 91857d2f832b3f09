"""Live trials in a studio: start, countdown, give up, e-stop, the scoreboard, recorded events and watch mode.

The studio is built but not started, so the test thread owns the loop and ticks it by hand: the same
``Studio._on_tick`` path as ``serve``, without waiting on a 120 Hz thread. The watch-mode test uses its own
loop on a simulated clock, as the headless runner does.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from teleop_studio.console.trial_panel import FAILURE_RGB, TrialPanel, scoreboard_markdown
from teleop_studio.control.loop import ControlLoop, LoopConfig
from teleop_studio.data.reading import DemoReader
from teleop_studio.live_trials import LiveTrialError, LiveTrials, LiveTrialsConfig
from teleop_studio.models.registry import make_retargeter
from teleop_studio.operators.gizmo import GizmoSource
from teleop_studio.serve import ServeConfig, Studio
from teleop_studio.sim.world import SimWorld


@pytest.fixture(scope="module")
def studio() -> Iterator[Studio]:
    s = Studio(ServeConfig(source="gizmo", retargeter="ik", sensors=False, console_port=0, headset_port=0))
    s.console.start()  # its redraw thread runs the studio's own trial panel meanwhile; the loop is ours to tick
    yield s
    s.close()


@pytest.fixture
def trials(studio: Studio) -> Iterator[LiveTrials]:
    """A fresh LiveTrials with a short countdown on the studio's world and loop, fed by ``Studio._on_tick``."""
    live = LiveTrials(studio.world, studio.loop, studio.recorder, LiveTrialsConfig(countdown_s=0.05))
    original, studio.trials = studio.trials, live
    yield live
    studio.loop.request_reset_estop()
    studio.loop.tick()
    studio.trials = original


def _arm_status(studio: Studio) -> str:
    status = studio.loop.status()
    assert status is not None
    return status.arms["right"].status


def _tick_until(studio: Studio, done: Callable[[], bool], max_ticks: int = 600) -> None:
    for _ in range(max_ticks):
        studio.loop.tick()
        if done():
            return
    raise AssertionError(f"condition not met in {max_ticks} ticks")


def test_start_countdown_give_up_and_the_scoreboard_row(studio: Studio, trials: LiveTrials, tmp_path: Path) -> None:
    path = studio.start_recording(tmp_path / "session.mcap")
    number = trials.start(time_limit_s=30.0, operator="tester")
    assert number == 1 and trials.status().phase == "starting"
    with pytest.raises(LiveTrialError, match="already under way"):
        trials.start()

    _tick_until(studio, lambda: trials.status().phase == "countdown")
    status = trials.status()
    assert status.config is not None and status.config.time_limit_s == 30.0 and status.config.retargeter == "ik"
    assert status.box_start_xy_m is not None
    studio.loop.tick()
    assert _arm_status(studio) == "hold_paused"  # nothing moves before the start signal
    _tick_until(studio, lambda: trials.status().phase == "running")
    studio.loop.tick()
    assert _arm_status(studio) != "hold_paused" and not studio.loop.gate.paused
    assert trials.status().trial is not None and trials.status().trial.time_left_s <= 30.0  # type: ignore[union-attr]

    trials.give_up("changed my mind")
    _tick_until(studio, lambda: trials.status().phase == "done")
    (row,) = trials.scoreboard()
    assert (row.number, row.result.outcome, row.result.reason) == (1, "gave_up", "changed my mind")
    assert (row.result.operator, row.source, row.watched) == ("tester", "gizmo", False)
    assert trials.status().result == row.result
    studio.stop_recording()

    events = {e.name: e.fields for e in DemoReader(path).events()}
    assert {"trial.reset", "trial.countdown", "trial.running", "trial.outcome", "trial.result"} <= set(events)
    assert events["trial.result"]["outcome"] == "gave_up" and events["trial.result"]["source"] == "gizmo"


def test_the_trial_panel_shows_the_outcome_and_the_scoreboard(studio: Studio, trials: LiveTrials) -> None:
    panel = TrialPanel(studio.console.server, trials, studio.world.scene, lambda c: True, lambda c: None, order=99)
    trials.start(time_limit_s=20.0)
    _tick_until(studio, lambda: trials.status().phase == "running")
    panel.redraw()
    assert "GO" in panel.handles.clock.content and panel.handles.give_up.disabled is False
    assert panel.marks.box_a.visible and panel.marks.zone_b.wireframe
    trials.give_up()
    _tick_until(studio, lambda: trials.status().phase == "done")
    panel.redraw()
    assert "GAVE_UP" in panel.handles.clock.content
    assert "| 1 | ik | human (gizmo) | gave_up |" in panel.handles.scoreboard.content
    assert panel.handles.scoreboard.content == scoreboard_markdown(trials.scoreboard())
    assert not panel.marks.box_a.visible and panel.marks.zone_b.color == FAILURE_RGB


def test_estop_during_a_trial_ends_it_as_estopped(studio: Studio, trials: LiveTrials) -> None:
    trials.start(time_limit_s=30.0)
    _tick_until(studio, lambda: trials.status().phase == "running")
    studio.loop.request_estop("test e-stop")
    _tick_until(studio, lambda: trials.status().phase == "done")
    (row,) = trials.scoreboard()
    assert row.result.outcome == "estopped"
    assert "test e-stop" in row.result.reason

    with pytest.raises(LiveTrialError, match="e-stop is latched"):  # a new trial would end at once
        trials.start()
    studio.loop.request_reset_estop()
    studio.loop.tick()
    assert trials.start() == 2


def test_the_consoles_scene_reset_ends_a_trial_under_way(studio: Studio, trials: LiveTrials) -> None:
    """Reset scene puts the box back at A; the trial must not go on judging a teleported box."""
    assert not trials.end_for_scene_reset()  # nothing under way: nothing to end
    trials.start(time_limit_s=30.0)
    _tick_until(studio, lambda: trials.status().phase == "running")
    original, studio.console.trials = studio.console.trials, trials
    try:
        studio.console._reset_scene()  # what the button does
    finally:
        studio.console.trials = original
    _tick_until(studio, lambda: trials.status().phase == "done")
    (row,) = trials.scoreboard()
    assert (row.result.outcome, row.result.reason) == ("gave_up", "the scene was reset during the trial")


def test_give_up_before_the_start_cancels_it(studio: Studio, trials: LiveTrials) -> None:
    trials.start()
    trials.give_up()
    _tick_until(studio, lambda: trials.status().phase == "idle")
    for _ in range(5):
        studio.loop.tick()
    assert trials.scoreboard() == () and trials.status().phase == "idle"


def test_bad_requests_say_what_is_wrong(studio: Studio, trials: LiveTrials) -> None:
    with pytest.raises(LiveTrialError, match="time_limit_s"):
        trials.start(time_limit_s=-1.0)
    with pytest.raises(LiveTrialError, match="arm must be one of"):
        trials.start(arm="middle")  # type: ignore[arg-type]
    with pytest.raises(LiveTrialError, match="operator_0_careful"):
        trials.watch("nobody")
    assert trials.status().phase == "idle"


class _SimClock:
    def __init__(self) -> None:
        self.t_s = 500.0

    def __call__(self) -> float:
        return self.t_s


def test_watch_mode_drives_through_the_loop_then_gives_the_source_back() -> None:
    world, clock = SimWorld("pick_and_place"), _SimClock()
    gizmo = GizmoSource(clock=clock)
    config = LoopConfig(wake_on_input=False)
    loop = ControlLoop(world, gizmo, make_retargeter("ik"), config, clock=clock)
    try:
        live = LiveTrials(world, loop, config=LiveTrialsConfig(countdown_s=0.1), clock=clock)
        loop.on_tick = live.on_tick
        loop.tick()
        live.watch("operator_1_brisk", time_limit_s=30.0)
        ee0 = loop.robot_state().arms["right"].T_base_ee[:3, 3].copy()
        active_ticks = 0
        for _ in range(int(4.0 * config.rate_hz)):  # 4 s of simulated time: the operator reaches for the box
            clock.t_s += 1.0 / config.rate_hz
            status = loop.tick()
            active_ticks += status.arms["right"].status == "active"
        assert loop.source.name == "watch:operator_1_brisk"
        assert live.status().watching == "operator_1_brisk" and live.status().phase == "running"
        assert active_ticks > 100, "the simulated operator's frames never passed the gate"
        moved = loop.robot_state().arms["right"].T_base_ee[:3, 3] - ee0
        assert float(abs(moved).max()) > 0.03, f"the gripper barely moved ({moved} m)"

        live.give_up("watched long enough")
        for _ in range(3):
            clock.t_s += 1.0 / config.rate_hz
            loop.tick()
        (row,) = live.scoreboard()
        assert row.watched and row.result.outcome == "gave_up" and row.result.operator == "operator_1_brisk"
        assert loop.source is gizmo, "watch mode must give the operator source back"
    finally:
        world.close()
