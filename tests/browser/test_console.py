"""The operator console in headless Chromium: it renders, its e-stop latches, and it obeys the token."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest

from teleop_studio.serve import ServeConfig, Studio


@pytest.fixture(scope="module")
def studio() -> Iterator[Studio]:
    s = Studio(ServeConfig(source="gizmo", console_port=0, headset_port=0, sensors=True)).start()
    yield s
    s.close()


def _wait(predicate, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError("condition not met in time")


def test_console_renders_and_estop_latches_until_a_token_holder_resets(studio: Studio, chromium_browser) -> None:
    page = chromium_browser.new_page(viewport={"width": 1280, "height": 800})
    page.goto(f"http://127.0.0.1:{studio.console.port}")
    page.wait_for_selector("canvas", timeout=20_000)
    page.wait_for_function(
        "() => [...document.querySelectorAll('button')].some(b => b.textContent.includes('E-STOP'))", timeout=20_000
    )
    _wait(lambda: studio.console.frames_sent()["cloud"] > 0, timeout_s=20.0)
    time.sleep(1.5)  # let the cloud and the meshes reach the canvas
    import cv2

    shot = cv2.imdecode(np.frombuffer(page.locator("canvas").first.screenshot(), np.uint8), cv2.IMREAD_COLOR)
    assert shot is not None and shot.std() > 10.0, "the 3-D canvas looks blank"
    distinct = len(np.unique(shot.reshape(-1, 3) // 16, axis=0))
    assert distinct > 20, f"the 3-D canvas shows only {distinct} colour bins"

    page.get_by_role("button", name="E-STOP", exact=True).click()
    _wait(lambda: studio.loop.status().estop)
    page.wait_for_function(
        "() => [...document.querySelectorAll('button')].some(b => b.textContent.includes('E-STOP LATCHED'))",
        timeout=5_000,
    )
    time.sleep(0.5)
    assert studio.loop.status().estop, "the e-stop must stay latched"
    assert all(arm.status == "estop" for arm in studio.loop.status().arms.values())

    # Without the token, reset does nothing.
    page.get_by_role("button", name="Reset e-stop").click(force=True)
    time.sleep(0.5)
    assert studio.loop.status().estop

    # viser's label is not tied to its input, so find the input in the label's row.
    token_box = page.locator(
        "xpath=//label[text()='Control token']/ancestor::div[contains(@class,'mantine-Flex-root')][1]//input"
    )
    token_box.fill(studio.gateway.token)
    page.get_by_role("button", name="Take control").click()
    _wait(lambda: studio.access.holder is not None)
    page.get_by_role("button", name="Reset e-stop").click()
    _wait(lambda: not studio.loop.status().estop)
    page.close()
