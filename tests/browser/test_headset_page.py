"""The real headset page in headless Chromium with an emulated Quest 3, streaming into a real gateway."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import pytest
from iwer_helpers import EmulatedHeadset

from teleop_studio.operators.webxr_gateway import HeadsetStatus, WebXRGateway
from teleop_studio.types import OperatorFrame

STALE_WATCHDOG_S = 0.25


@pytest.fixture
def gateway() -> Iterator[WebXRGateway]:
    status = HeadsetStatus(deadman_held=True, estop_latched=False, hold_reason=None)
    with WebXRGateway(status_provider=lambda: status) as gw:
        yield gw


def wait_for(gw: WebXRGateway, condition: Callable[[OperatorFrame], bool], timeout_s: float = 5.0) -> OperatorFrame:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        latest = gw.latest()
        if latest is not None and condition(latest):
            return latest
        time.sleep(0.01)
    raise AssertionError(f"no frame met the condition in {timeout_s} s; latest: {gw.latest()}")


def assert_frames_stop(gw: WebXRGateway) -> None:
    """After a short settle, nothing new arrives for longer than the control loop's stale watchdog."""
    time.sleep(0.1)
    writes = gw.slot.writes
    time.sleep(2 * STALE_WATCHDOG_S)
    assert gw.slot.writes == writes, f"{gw.slot.writes - writes} frames arrived after the pause"


@pytest.fixture
def headset(gateway: WebXRGateway, headset_page) -> EmulatedHeadset:
    page = headset_page(gateway.url)
    page.wait_for_function("() => document.getElementById('connection').textContent === 'connected'", timeout=10_000)
    headset = EmulatedHeadset(page)
    headset.enter_vr()
    return headset


def test_grip_held_controller_motion_arrives_in_the_operator_frame(gateway: WebXRGateway, headset) -> None:
    headset.set_controller_pose("right", [0.2, 1.2, -0.3])
    headset.set_button("right", "squeeze", 1.0)
    start = wait_for(gateway, lambda f: f.right is not None and f.right.squeeze > 0.99)
    for step in range(1, 6):  # push the controller forward (WebXR -z) over a few frames
        headset.set_controller_pose("right", [0.2, 1.2, -0.3 - 0.04 * step])
        time.sleep(0.03)
    assert start.right is not None
    x0_m, y0_m = start.right.grip.position_m[:2]
    moved = wait_for(gateway, lambda f: f.right is not None and f.right.grip.position_m[0] > x0_m + 0.15)
    assert moved.source == "webxr" and moved.right is not None and moved.right.squeeze == pytest.approx(1.0)
    assert moved.right.grip.position_m[0] - x0_m == pytest.approx(0.2, abs=0.02)  # -z WebXR = +x operator
    assert abs(moved.right.grip.position_m[1] - y0_m) < 0.02
    assert moved.head.position_m[2] > 1.0  # the emulated head stands up: WebXR +y -> operator +z
    assert headset.page.text_content("#arm") == "active" and headset.page.text_content("#role") == "control"


def test_hidden_page_stops_frames(gateway: WebXRGateway, headset) -> None:
    wait_for(gateway, lambda f: True)
    headset.hide_page()
    assert_frames_stop(gateway)
    assert gateway.stats().pauses == 1


def test_hidden_xr_session_stops_frames(gateway: WebXRGateway, headset) -> None:
    wait_for(gateway, lambda f: True)
    headset.set_xr_visibility("hidden")
    assert_frames_stop(gateway)
    assert gateway.stats().pauses == 1


def test_ended_session_stops_frames(gateway: WebXRGateway, headset) -> None:
    wait_for(gateway, lambda f: True)
    headset.end_session()
    assert_frames_stop(gateway)
    assert gateway.stats().pauses == 1
    assert headset.page.text_content("#xr") == "ended"
