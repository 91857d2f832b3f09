"""End to end: the headset page (IWER-emulated Quest 3) drives the simulated Baxter through the whole stack.

Browser -> gateway -> control loop (safety gate, IK retargeter with clutch) -> pybullet. The IK baseline's
transfer is identity rotation and scale 1 (operator x forward = robot x forward), so a 10 cm push forward of
the right controller must move the right gripper about 10 cm along the robot's +x.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest
from iwer_helpers import EmulatedHeadset

from teleop_studio.serve import ServeConfig, Studio

START_XR = np.array([0.2, 1.1, -0.3])  # WebXR: right hand in front of the operator's chest


@pytest.fixture
def studio() -> Iterator[Studio]:
    s = Studio(ServeConfig(source="webxr", retargeter="ik", console_port=0, headset_port=0, sensors=False)).start()
    yield s
    s.close()


def _ee(studio: Studio) -> np.ndarray:
    return studio.loop.robot_state().arms["right"].T_base_ee[:3, 3].copy()


def _wait(predicate, timeout_s: float = 10.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f"{what} not met in {timeout_s} s")


def _move(headset: EmulatedHeadset, start: np.ndarray, delta: np.ndarray, steps: int = 20) -> None:
    """Move in small steps (at ~35 browser frames/s) so no sample jumps more than the gate's 5 cm."""
    for i in range(1, steps + 1):
        headset.set_controller_pose("right", (start + delta * i / steps).tolist())
        time.sleep(0.04)


def _engaged_headset(studio: Studio, headset_page) -> EmulatedHeadset:
    """The headset page connected and in VR, the right controller at START_XR with the grip held."""
    page = headset_page(studio.gateway.url)
    page.wait_for_function("() => document.getElementById('connection').textContent === 'connected'", timeout=10_000)
    headset = EmulatedHeadset(page)
    headset.enter_vr()
    headset.set_controller_pose("right", START_XR.tolist())
    headset.set_button("right", "squeeze", 1.0)
    _wait(lambda: studio.loop.status().arms["right"].status == "active", what="right arm active with the grip held")
    return headset


def test_grip_held_motion_moves_the_gripper_release_and_close_hold(studio: Studio, headset_page) -> None:
    headset = _engaged_headset(studio, headset_page)
    time.sleep(0.3)
    before = _ee(studio)

    _move(headset, START_XR, np.array([0.0, 0.0, -0.10]))  # WebXR -z = forward
    time.sleep(1.5)  # the arm follows within its velocity limits
    moved = _ee(studio) - before
    assert moved[0] == pytest.approx(0.10, abs=0.03), f"gripper moved {moved} m, expected ~+0.10 m in x"
    assert abs(moved[1]) < 0.03 and abs(moved[2]) < 0.03

    # Grip released: the arm holds however the controller moves.
    headset.set_button("right", "squeeze", 0.0)
    _wait(lambda: studio.loop.status().arms["right"].status == "hold_deadman", what="deadman hold")
    held = _ee(studio)
    _move(headset, START_XR + [0, 0, -0.10], np.array([0.0, 0.10, 0.0]))
    time.sleep(0.5)
    assert np.linalg.norm(_ee(studio) - held) < 0.01

    # Grip held again, then the session ends: the stale watchdog holds the arm within 250 ms of sim time.
    headset.set_button("right", "squeeze", 1.0)
    _wait(lambda: studio.loop.status().arms["right"].status == "active", what="re-engaged")
    headset.end_session()
    t_end = studio.loop.status().sim_time_s
    _wait(lambda: studio.loop.status().arms["right"].status == "hold_stale", timeout_s=3.0, what="stale hold")
    held_after = studio.loop.status().sim_time_s - t_end
    assert held_after < 0.25 + 0.1, f"held {held_after:.3f} s of sim time after the session ended"


def test_hidden_page_holds_the_arm_within_the_watchdog(studio: Studio, headset_page) -> None:
    headset = _engaged_headset(studio, headset_page)
    headset.hide_page()
    t_hidden = studio.loop.status().sim_time_s
    _wait(lambda: studio.loop.status().arms["right"].status == "hold_stale", timeout_s=3.0, what="stale hold")
    assert studio.loop.status().sim_time_s - t_hidden < 0.25 + 0.1
    held = _ee(studio)
    _move(headset, START_XR, np.array([0.0, 0.0, -0.10]))  # the hidden page sends nothing: no motion
    assert np.linalg.norm(_ee(studio) - held) < 0.01
