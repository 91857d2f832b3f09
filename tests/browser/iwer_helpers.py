"""Drive an IWER-emulated Meta Quest 3 in a Playwright page: enter VR, move controllers, press buttons.

IWER is injected as an init script so the production page holds no emulation code; the device lives in
``window.__iwerDevice``. Positions and quaternions here are WebXR's (y up, -z forward; xyzw), because that
is what IWER emulates; the gateway converts to the operator frame.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:  # importable without playwright, so conftest can skip cleanly when it is missing
    from playwright.sync_api import BrowserContext, Page

REPO_ROOT = Path(__file__).resolve().parents[2]
IWER_BUILD = REPO_ROOT / "node_modules" / "iwer" / "build" / "iwer.min.js"

# headless Chromium has its own empty navigator.xr: without forceInstall IWER 2.5 silently does nothing.
IWER_SETUP_JS = """
window.__iwerDevice = new IWER.XRDevice(IWER.metaQuest3);
window.__iwerDevice.installRuntime({ forceInstall: true });
"""

Hand = Literal["left", "right"]


def install_iwer(context: BrowserContext) -> None:
    """Every page opened in ``context`` gets an emulated headset before its own scripts run."""
    context.add_init_script(path=str(IWER_BUILD))
    context.add_init_script(script=IWER_SETUP_JS)


class EmulatedHeadset:
    """The operator's side of a test: what a person would do with a Quest, scripted."""

    def __init__(self, page: Page) -> None:
        self.page = page

    def enter_vr(self, timeout_ms: float = 10_000) -> None:
        self.page.wait_for_selector("#enter-vr:not([disabled])", timeout=timeout_ms)
        self.page.click("#enter-vr")
        self.page.wait_for_function("() => document.getElementById('xr').textContent === 'visible'", timeout=timeout_ms)

    def set_controller_pose(
        self, hand: Hand, position_m: Sequence[float], quat_xyzw: Sequence[float] = (0.0, 0.0, 0.0, 1.0)
    ) -> None:
        self._device_call(
            """(d, [hand, p, q]) => {
                d.controllers[hand].position.set(p[0], p[1], p[2]);
                d.controllers[hand].quaternion.set(q[0], q[1], q[2], q[3]);
            }""",
            [hand, list(position_m), list(quat_xyzw)],
        )

    def set_head_pose(self, position_m: Sequence[float], quat_xyzw: Sequence[float] = (0.0, 0.0, 0.0, 1.0)) -> None:
        self._device_call(
            "(d, [p, q]) => { d.position.set(p[0], p[1], p[2]); d.quaternion.set(q[0], q[1], q[2], q[3]); }",
            [list(position_m), list(quat_xyzw)],
        )

    def set_button(self, hand: Hand, button_id: str, value: float) -> None:
        """``button_id``: IWER's names for a Quest 3 controller: trigger, squeeze, thumbstick, a-button, ..."""
        call = "(d, [hand, id, v]) => d.controllers[hand].updateButtonValue(id, v)"
        self._device_call(call, [hand, button_id, value])

    def set_xr_visibility(self, state: Literal["visible", "visible-blurred", "hidden"]) -> None:
        self._device_call("(d, s) => d.updateVisibilityState(s)", state)

    def hide_page(self) -> None:
        """Emulate the tab going to the background (headless pages are always 'visible')."""
        self.page.evaluate(
            """() => {
                Object.defineProperty(document, 'visibilityState', { configurable: true, get: () => 'hidden' });
                document.dispatchEvent(new Event('visibilitychange'));
            }"""
        )

    def end_session(self) -> None:
        self.page.evaluate("() => window.__iwerDevice.activeSession.end()")

    def _device_call(self, js_function: str, argument: object) -> None:
        self.page.evaluate(f"(arg) => ({js_function})(window.__iwerDevice, arg)", json.loads(json.dumps(argument)))
