"""The console's side panel: access, controls, status and the wrist-camera panes."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import viser

from teleop_studio.control.status import LoopStatus

CLOUD_DENSITIES: dict[str, int | None] = {"20k points": 20_000, "77k points": 76_800, "full (307k)": None}


@dataclass
class AccessPanel:
    """Per client (viser syncs shared inputs to every client, so a shared token box would show the token)."""

    token: viser.GuiTextHandle
    unlock: viser.GuiButtonHandle
    release: viser.GuiButtonHandle
    note: viser.GuiMarkdownHandle


def build_access_panel(client: viser.ClientHandle) -> AccessPanel:
    gui = client.gui
    with gui.add_folder("Access", order=0):
        token = gui.add_text("Control token", initial_value="")
        unlock = gui.add_button("Take control")
        release = gui.add_button("Release control")
        note = gui.add_markdown("Watching. Enter the token printed by `teleop-studio serve` to take control.")
    return AccessPanel(token, unlock, release, note)


@dataclass
class PanelHandles:
    source: viser.GuiDropdownHandle
    retargeter: viser.GuiDropdownHandle
    estop: viser.GuiButtonHandle
    reset_estop: viser.GuiButtonHandle
    reset_scene: viser.GuiButtonHandle
    record: viser.GuiButtonHandle
    cloud_density: viser.GuiDropdownHandle
    gizmo_deadman: dict[str, viser.GuiCheckboxHandle]
    gizmo_gripper: dict[str, viser.GuiCheckboxHandle]
    status: viser.GuiMarkdownHandle
    wrist: dict[str, viser.GuiImageHandle]


def build_panels(
    server: viser.ViserServer, sources: list[str], retargeters: list[str], source: str, retargeter: str
) -> PanelHandles:
    gui = server.gui
    with gui.add_folder("Control", order=1):
        estop = gui.add_button("E-STOP", color="red", icon=viser.Icon.HAND_STOP)
        reset_estop = gui.add_button("Reset e-stop", disabled=True)
        src = gui.add_dropdown("Input source", options=tuple(sources), initial_value=source)
        ret = gui.add_dropdown("Retargeter", options=tuple(retargeters), initial_value=retargeter)
        reset_scene = gui.add_button("Reset scene")
        record = gui.add_button("Start recording", disabled=True, hint="one MCAP file per session (Foxglove schemas)")
    with gui.add_folder("Gizmos (input source 'gizmo')"):
        deadman = {s: gui.add_checkbox(f"{s} deadman (hold to move)", initial_value=False) for s in ("left", "right")}
        gripper = {s: gui.add_checkbox(f"{s} gripper closed", initial_value=False) for s in ("left", "right")}
    with gui.add_folder("Status"):
        status = gui.add_markdown("starting...")
    with gui.add_folder("Cameras"):
        density = gui.add_dropdown("Head cloud density", options=tuple(CLOUD_DENSITIES), initial_value="77k points")
        blank = np.zeros((200, 320, 3), np.uint8)
        wrist = {
            s: gui.add_image(blank, label=f"{s} wrist camera", format="jpeg", jpeg_quality=80)
            for s in ("left", "right")
        }
    return PanelHandles(src, ret, estop, reset_estop, reset_scene, record, density, deadman, gripper, status, wrist)


def status_markdown(status: LoopStatus | None, holder: int | None, extra: dict[str, str]) -> str:
    if status is None:
        return "control loop starting..."
    state = "E-STOP LATCHED" if status.estop else "running"
    age = "-" if status.input_age_ms is None else f"{status.input_age_ms:.0f} ms"
    lines = [
        f"**{state}** · sim {status.sim_time_s:7.2f} s · loop {status.loop_rate_hz:5.1f} Hz",
        f"source **{status.source}** · retargeter **{status.retargeter}** · control held by client {holder or '-'}",
        f"input {status.input_rate_hz:5.1f} Hz, age {age}",
    ]
    for side, arm in status.arms.items():
        lines.append(f"- {side}: `{arm.status}` deadman {'held' if arm.deadman_held else 'released'} — {arm.reason}")
    if status.input_to_command_ms is not None:
        lat = status.input_to_command_ms
        lines.append(f"input→command p50 {lat.median_ms:.2f} ms, p99 {lat.p99_ms:.2f} ms")
    stages = ", ".join(f"{name} {s.median_ms:.2f}" for name, s in status.stage_ms.items())
    if stages:
        lines.append(f"stages (p50 ms): {stages}")
    lines += [f"{k}: {v}" for k, v in extra.items()]
    return "\n\n".join(lines)


def guarded(
    may_control: Callable[[int | None], bool],
    refuse: Callable[[int], None],
    action: Callable[[viser.GuiEvent], None],
) -> Callable[[viser.GuiEvent], None]:
    """Act only for the controlling client; for anyone else call ``refuse(client_id)`` (which should put the
    shared widget back, since viser has already shown the refused value to everyone). Server-side value
    changes (``client is None``, e.g. that very revert) are ignored."""

    def callback(event: viser.GuiEvent) -> None:
        if event.client is None:
            return
        if not may_control(event.client.client_id):
            refuse(event.client.client_id)
            return
        action(event)

    return callback


def set_value(handle: viser.GuiInputHandle, value: object) -> None:
    """Set a widget from the server side (viser 1.1.1 types ``value`` read-only; its setter exists)."""
    handle.value = value  # type: ignore[misc]
