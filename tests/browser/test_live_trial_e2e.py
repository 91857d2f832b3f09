"""End to end: a live trial started in the console and done through the headset page scores a success.

Two browser pages, as in a session: the experimenter's console (takes control with the token, clicks
"Start trial", reads the scoreboard) and the operator's headset page (an IWER-emulated Quest 3). The
scripted operator plays a person doing the pick-and-place with the IK baseline (clutch, scale 1, identity
rotation: hand displacement = gripper displacement): hold grip, move above box A, descend, pull the
trigger, lift, carry over zone B, lower, let go. Like a person it watches the gripper and corrects what it
sees (it reads the robot state the console draws), so arm sag or IK error cannot make it miss.

Every wait is on a condition with a deadline; no step depends on the machine's speed.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from iwer_helpers import EmulatedHeadset

from teleop_studio.control.status import ArmLoopStatus
from teleop_studio.live_trials import LiveTrials
from teleop_studio.serve import ServeConfig, Studio

pytestmark = pytest.mark.slow  # 45-75 s on 2 cores: two page loads of the console, 3 s countdown, ~10 s trial

START_XR = np.array([0.2, 1.1, -0.3])  # WebXR: right hand in front of the operator's chest
STEP_M = 0.008  # per controller update: well under the gate's 5 cm jump limit at any browser frame rate
# Near the box, slowly: a hand faster than the joints' velocity limits bends the gripper's path (the gate
# clamps each joint's step), and 4.5 mm of clearance per finger is all there is around the box.
FINE_STEP_M = 0.002
# The finger tips reach ~8 mm below the tool tip and the box top is 3 cm above its centre: line up with the
# tip 6 cm above the centre (the fingers ~2 cm clear of the box), then go down slowly.
LINE_UP_M = 0.06
HOVER_M = 0.12  # tip above the box centre before descending / after lifting
RELEASE_ABOVE_M = 0.004  # box centre above its resting height when the gripper opens
# The console page stalls its main thread for ~10 s while it builds the robot's meshes in software WebGL.
CONSOLE_TIMEOUT_MS = 90_000


@pytest.fixture
def studio() -> Iterator[Studio]:
    s = Studio(ServeConfig(source="webxr", retargeter="ik", sensors=False, console_port=0, headset_port=0)).start()
    yield s
    s.close()


def _wait(predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f"{what}: not within {timeout_s} s")


def _right_arm(studio: Studio) -> ArmLoopStatus:
    status = studio.loop.status()
    assert status is not None  # Studio ticks once before it returns
    return status.arms["right"]


def _xr_from_operator(delta_op_m: np.ndarray) -> np.ndarray:
    """Operator axes (x forward, y left, z up) -> WebXR axes (x right, y up, -z forward)."""
    return np.array([-delta_op_m[1], delta_op_m[2], -delta_op_m[0]])


class ScriptedOperator:
    """The right hand of a person who holds the grip and servoes the gripper tip (or the held box) to targets."""

    def __init__(self, studio: Studio, headset: EmulatedHeadset):
        self.studio, self.headset = studio, headset
        self.hand_op_m = np.zeros(3)  # hand displacement since START_XR, operator frame
        self.box_index = studio.world.scene.object_index("box")
        self.trace: list[str] = []  # what they saw and did, for the failure message

    def tip_m(self) -> np.ndarray:
        T_base_ee = self.studio.loop.robot_state().arms["right"].T_base_ee
        return (self.studio.world.T_world_base @ np.append(T_base_ee[:3, 3], 1.0))[:3]

    def box_m(self) -> np.ndarray:
        snapshot, _ = self.studio.snapshots.get()
        assert snapshot is not None
        return np.asarray(snapshot.object_poses[self.box_index][:3])

    def _glide(self, hand_goal_op_m: np.ndarray, step_m: float) -> None:
        """Move the hand in steps of ``step_m`` (one per controller update) to ``hand_goal_op_m``."""
        start, delta = self.hand_op_m.copy(), hand_goal_op_m - self.hand_op_m
        steps = max(1, int(np.ceil(np.linalg.norm(delta) / step_m)))
        for i in range(1, steps + 1):
            self.hand_op_m = start + delta * i / steps
            self.headset.set_controller_pose("right", (START_XR + _xr_from_operator(self.hand_op_m)).tolist())
            time.sleep(0.03)

    def _settle(self, timeout_s: float) -> None:
        """Wait until the arm follows and its tip has stopped (< 1 mm in each of two 0.15 s windows)."""
        deadline = time.monotonic() + timeout_s
        last, still = self.tip_m(), 0
        while time.monotonic() < deadline and still < 2:
            time.sleep(0.15)
            now = self.tip_m()
            active = _right_arm(self.studio).status == "active"
            still = still + 1 if active and np.linalg.norm(now - last) < 0.001 else 0
            last = now

    def move_to(
        self,
        goal_m: np.ndarray,
        tolerance_m: float,
        point: str = "tip",
        step_m: float = STEP_M,
        timeout_s: float = 30.0,
    ) -> None:
        """Glide by the error they see, wait for the arm, look again; the clutch may re-anchor after a stale
        stream, so only what is seen counts, never where the hand is."""
        deadline = time.monotonic() + timeout_s
        while True:
            seen = self.tip_m() if point == "tip" else self.box_m()
            error = goal_m - seen
            status = _right_arm(self.studio)
            self.trace.append(f"{point} {np.round(seen, 4)} error {np.round(error, 4)} gate {status.status}")
            if np.linalg.norm(error) < tolerance_m:
                return
            if time.monotonic() > deadline:
                recent = "\n".join(self.trace[-8:])
                raise AssertionError(f"{point} not within {tolerance_m} m of {goal_m} in {timeout_s} s:\n{recent}")
            self._glide(self.hand_op_m + error, step_m)
            self._settle(timeout_s=8.0)


def _open_console(chromium_browser, studio: Studio):
    """The experimenter's console; a small viewport, since software WebGL on 2 cores pays per pixel."""
    page = chromium_browser.new_page(viewport={"width": 720, "height": 900})
    page.goto(f"http://127.0.0.1:{studio.console.port}")
    page.get_by_role("button", name="Start trial").wait_for(timeout=CONSOLE_TIMEOUT_MS)
    return page


def _take_control_and_start(page, studio: Studio) -> None:
    # viser's label is not tied to its input, so find the input in the label's row.
    token_box = page.locator(
        "xpath=//label[text()='Control token']/ancestor::div[contains(@class,'mantine-Flex-root')][1]//input"
    )
    token_box.fill(studio.gateway.token, timeout=CONSOLE_TIMEOUT_MS)
    page.get_by_role("button", name="Take control").click(timeout=CONSOLE_TIMEOUT_MS)
    _wait(lambda: studio.access.holder is not None, 20.0, "the console took control")
    page.get_by_role("button", name="Start trial").click(timeout=CONSOLE_TIMEOUT_MS)


def _pick_and_place(person: ScriptedOperator, trials: LiveTrials) -> None:
    """What the person does once the clock runs: every approach is re-aimed at where the box is now."""
    scene = person.studio.world.scene
    assert scene.target_zone is not None and scene.table_top_z_m is not None
    person.move_to(person.box_m() + [0.0, 0.0, HOVER_M], tolerance_m=0.004)  # above A
    person.move_to(person.box_m() + [0.0, 0.0, LINE_UP_M], tolerance_m=0.0025)  # fingers just above it, lined up
    person.move_to(person.box_m(), tolerance_m=0.0025, step_m=FINE_STEP_M)  # down, the box between the fingers
    person.headset.set_button("right", "trigger", 1.0)
    _wait(lambda: trials.status().trial.box_held, 5.0, "the gripper holds the box")  # type: ignore[union-attr]
    resting_z = scene.table_top_z_m + scene.object("box").size_m[2]
    zone = np.array(scene.target_zone.center_xy_m)
    person.move_to(person.tip_m() + [0.0, 0.0, HOVER_M], tolerance_m=0.01)  # lift
    person.move_to(np.array([*zone, resting_z + HOVER_M]), tolerance_m=0.008, point="box")  # over B
    person.move_to(np.array([*zone, resting_z + 0.03]), tolerance_m=0.006, point="box")  # lower
    person.move_to(np.array([*zone, resting_z + RELEASE_ABOVE_M]), tolerance_m=0.004, point="box", step_m=FINE_STEP_M)
    person.headset.set_button("right", "trigger", 0.0)  # let go


def test_live_trial_through_the_headset_page_scores_a_success(studio: Studio, chromium_browser, headset_page) -> None:
    trials = studio.trials
    assert trials is not None
    page = headset_page(studio.gateway.url)
    page.wait_for_function("() => document.getElementById('connection').textContent === 'connected'", timeout=20_000)
    headset = EmulatedHeadset(page)
    headset.enter_vr(timeout_ms=20_000)
    headset.set_controller_pose("right", START_XR.tolist())

    console = _open_console(chromium_browser, studio)
    _take_control_and_start(console, studio)
    _wait(lambda: trials.status().phase in ("countdown", "running"), 10.0, "the trial was started")
    console.wait_for_function("() => document.body.innerText.includes('trial 1:')", timeout=CONSOLE_TIMEOUT_MS)
    # A headless Chromium drawing the 3-D console starves everything else on 2 cores (the headset page's
    # frames drop to a few Hz and go stale): the experimenter closes it and looks again at the end.
    console.close()
    _wait(lambda: trials.status().phase == "running", 10.0, "the countdown ended")
    t_go = time.monotonic()

    headset.set_button("right", "squeeze", 1.0)  # the clutch anchors at the neutral pose the reset left
    _wait(lambda: _right_arm(studio).status == "active", 10.0, "the right arm follows the hand")
    person = ScriptedOperator(studio, headset)
    try:
        _pick_and_place(person, trials)
        _wait(lambda: bool(trials.scoreboard()), 15.0, "the referee's verdict")
    except AssertionError as exc:
        saw = "\n".join(person.trace)
        events = "\n".join(f"{e.t_s:7.3f} s {e.name} {e.detail}" for e in trials.trial.events())
        raise AssertionError(
            f"{exc}\nwhat the scripted operator saw:\n{saw}\nwhat the referee saw:\n{events}"
        ) from None
    wall_s = time.monotonic() - t_go
    (row,) = trials.scoreboard()
    assert row.result.outcome == "success", f"{row.result.outcome}: {row.result.reason}\n" + "\n".join(person.trace)
    assert row.result.time_s < 60.0 and row.source == "webxr" and row.result.retargeter == "ik"
    console = _open_console(chromium_browser, studio)
    console.wait_for_function("() => document.body.innerText.includes('1/1 successes')", timeout=CONSOLE_TIMEOUT_MS)
    assert "SUCCESS" in console.inner_text("body")  # the outcome line, next to the scoreboard
    console.close()
    m = row.result.metrics
    print(
        f"\nlive trial: {row.result.outcome} in {row.result.time_s:.1f} s of trial time ({wall_s:.1f} s wall from go "
        f"to verdict), path {m.path_length_m:.2f} m, {m.grasp_attempts} grasp attempt(s)"
    )
