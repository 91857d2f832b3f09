"""The operator console: a viser app that shows the live simulation and sends requests to the control loop.

Threading: viser runs callbacks in its thread pool; they only call the loop's thread-safe ``request_*``
methods or the gizmo source's locked setters. One console thread redraws at ``redraw_hz`` from the newest
snapshot, sensor frame and loop status; it never touches the pybullet world, which the loop thread owns.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import viser

from teleop_studio.console.access import ControlAccess
from teleop_studio.console.panels import (
    CLOUD_DENSITIES,
    AccessPanel,
    PanelHandles,
    build_access_panel,
    build_panels,
    guarded,
    set_value,
    status_markdown,
)
from teleop_studio.console.scene_view import CloudView, ObjectsView, OperatorView, RobotView
from teleop_studio.console.trial_panel import TrialPanel
from teleop_studio.console.viser_guard import allow_hostnames, install_viser_origin_guard, rejected_handshakes
from teleop_studio.control.loop import ControlLoop
from teleop_studio.data import Recorder, RecorderStats
from teleop_studio.errors import TeleopError
from teleop_studio.geometry import quat_wxyz_from_matrix, transform_from_pos_quat_wxyz
from teleop_studio.latest import LatestValue
from teleop_studio.live_trials import LiveTrials
from teleop_studio.models.registry import RETARGETERS, make_retargeter
from teleop_studio.net import reachable_hosts
from teleop_studio.operators.gizmo import GizmoSource
from teleop_studio.operators.source import OperatorSource
from teleop_studio.robot.description import ArmSide, load_baxter
from teleop_studio.robot.fast_kinematics import NumpyTreeKinematics
from teleop_studio.sensors import SensorRig
from teleop_studio.sim.scenes import SceneSpec
from teleop_studio.types import SensorSnapshot

# The operator is drawn standing behind Baxter, facing the same way, so hand motions read like robot motions.
T_WORLD_OPERATOR = np.array([[1.0, 0, 0, -0.6], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])


@dataclass(frozen=True)
class RecordingControls:
    """What the record button may call; ``serve`` owns the recorder and what goes into it."""

    start: Callable[[], Path]
    stop: Callable[[], RecorderStats]
    recorder: Recorder


@dataclass(frozen=True)
class ConsoleConfig:
    host: str = "127.0.0.1"
    port: int = 8080
    redraw_hz: float = 20.0
    model_dir: Path | None = None  # where the retargeter dropdown loads correspondence models from (None: defaults)


class Console:
    def __init__(
        self,
        config: ConsoleConfig,
        scene: SceneSpec,
        T_world_base: np.ndarray,
        loop: ControlLoop,
        sources: dict[str, OperatorSource],
        gizmo: GizmoSource,
        snapshots: LatestValue[SensorSnapshot],
        rig: SensorRig | None,
        access: ControlAccess,
        recording: RecordingControls | None = None,
        trials: LiveTrials | None = None,
    ):
        self.config, self.loop, self.sources, self.gizmo = config, loop, sources, gizmo
        self.snapshots, self.rig, self.access, self.recording = snapshots, rig, access, recording
        self.T_world_base = T_world_base
        install_viser_origin_guard()
        allow_hostnames(reachable_hosts(config.host))
        self.server = viser.ViserServer(host=config.host, port=config.port, verbose=False)
        self.server.scene.set_up_direction("+z")
        self.server.scene.add_grid("/world/floor", width=4.0, height=4.0, cell_size=0.25, plane="xy")
        self.robot_view = RobotView(self.server, NumpyTreeKinematics(load_baxter().urdf_path.read_text()))
        self.objects_view = ObjectsView(self.server, scene.objects)
        self.cloud_view = CloudView(self.server, T_world_base)
        self.operator_view = OperatorView(self.server, T_WORLD_OPERATOR)
        status = loop.status()
        self.panels = build_panels(
            self.server,
            list(sources),
            sorted(RETARGETERS),
            status.source if status else next(iter(sources)),
            status.retargeter if status else "ik",
        )
        self.trials = trials
        self._wire(self.panels)
        self.trial_panel = (
            None if trials is None else TrialPanel(self.server, trials, scene, self.access.may_control, self._refuse)
        )
        self._gizmo_handles = self._add_gizmo_handles()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._redraw_forever, name="teleop-console", daemon=True)
        self._frames_sent = {"cloud": 0, "wrist": 0}
        self._recording_note = ""

    def _reset_scene(self) -> None:
        """A reset puts the box back at A: a trial under way cannot go on, so it ends first, with the reason."""
        if self.trials is not None:
            self.trials.end_for_scene_reset()
        self.loop.request_scene_reset()

    @property
    def port(self) -> int:
        return self.server.get_port()

    def frames_sent(self) -> dict[str, int]:
        """Cloud and wrist frames pushed to the browsers so far (a copy)."""
        return dict(self._frames_sent)

    def start(self) -> Console:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.server.stop()

    # -- wiring -------------------------------------------------------------------------------------------
    def _wire(self, p: PanelHandles) -> None:
        may = self.access.may_control
        self._access_panels: dict[int, AccessPanel] = {}
        self._accepted = {
            "source": p.source.value,
            "retargeter": p.retargeter.value,
            **{f"deadman_{s}": False for s in ("left", "right")},
            **{f"gripper_{s}": False for s in ("left", "right")},
        }
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)

        @p.estop.on_click  # stopping is always allowed, token or not
        def _(event: viser.GuiEvent) -> None:
            self.loop.request_estop("e-stop pressed in the console")

        p.reset_estop.on_click(guarded(may, self._refuse, lambda e: self.loop.request_reset_estop()))
        p.reset_scene.on_click(guarded(may, self._refuse, lambda e: self._reset_scene()))
        if self.recording is not None:
            p.record.disabled = False
            p.record.on_click(guarded(may, self._refuse, self._toggle_recording))

        def choose_source(event: viser.GuiEvent) -> None:
            self._accepted["source"] = p.source.value
            self.loop.request_source(self.sources[p.source.value])

        def choose_retargeter(event: viser.GuiEvent) -> None:
            name = p.retargeter.value
            try:  # build first: a missing model file keeps the old retargeter, and the dropdown says so
                retargeter = make_retargeter(name, self.config.model_dir)
            except TeleopError as exc:
                set_value(p.retargeter, self._accepted["retargeter"])
                panel = None if event.client_id is None else self._access_panels.get(event.client_id)
                if panel is not None:
                    panel.note.content = f"**Retargeter {name!r} not loaded**: {exc}"
                return
            self._accepted["retargeter"] = name
            self.loop.request_retargeter(retargeter)

        p.source.on_update(guarded(may, self._refuse, choose_source))
        p.retargeter.on_update(guarded(may, self._refuse, choose_retargeter))
        for side in ("left", "right"):
            p.gizmo_deadman[side].on_update(guarded(may, self._refuse, self._set_gizmo_flag(side, "deadman")))
            p.gizmo_gripper[side].on_update(guarded(may, self._refuse, self._set_gizmo_flag(side, "gripper")))

    def _toggle_recording(self, event: viser.GuiEvent) -> None:
        assert self.recording is not None
        try:
            if self.recording.recorder.recording:
                stats = self.recording.stop()
                self._recording_note = f"saved {stats.path} ({sum(stats.written.values())} messages)"
                self.panels.record.label = "Start recording"
            else:
                path = self.recording.start()
                self._recording_note = f"recording to {path}"
                self.panels.record.label = "Stop recording"
        except TeleopError as exc:  # an unwritable or full disk is reported; the robot is not affected
            self._recording_note = f"recording failed: {exc}"
            self.panels.record.label = "Start recording"

    def _on_connect(self, client: viser.ClientHandle) -> None:
        panel = build_access_panel(client)
        self._access_panels[client.client_id] = panel

        @panel.unlock.on_click
        def _(event: viser.GuiEvent) -> None:
            panel.note.content = self.access.try_unlock(client.client_id, panel.token.value)
            set_value(panel.token, "")

        @panel.release.on_click
        def _(event: viser.GuiEvent) -> None:
            self._release(client.client_id)
            panel.note.content = "Watching. You released control."

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self._access_panels.pop(client.client_id, None)
        self._release(client.client_id)

    def _release(self, client_id: int) -> None:
        """Hand control back; a controller that leaves must not leave a gizmo deadman held."""
        if self.access.may_control(client_id):
            for side in ("left", "right"):
                self.gizmo.set_deadman(side, False)
                self._accepted[f"deadman_{side}"] = False
                set_value(self.panels.gizmo_deadman[side], False)
        self.access.release(client_id)

    def _refuse(self, client_id: int) -> None:
        """Put every shared control back to its accepted value and tell that client why."""
        p = self.panels
        set_value(p.source, self._accepted["source"])
        set_value(p.retargeter, self._accepted["retargeter"])
        for side in ("left", "right"):
            set_value(p.gizmo_deadman[side], self._accepted[f"deadman_{side}"])
            set_value(p.gizmo_gripper[side], self._accepted[f"gripper_{side}"])
        panel = self._access_panels.get(client_id)
        if panel is not None:
            panel.note.content = (
                "**Locked**: take control with the token first (this moves the robot or clears a safety state)."
            )

    def _set_gizmo_flag(self, side: str, flag: str) -> Callable[[viser.GuiEvent], None]:
        boxes = self.panels.gizmo_deadman if flag == "deadman" else self.panels.gizmo_gripper
        setter = self.gizmo.set_deadman if flag == "deadman" else self.gizmo.set_gripper

        def apply(event: viser.GuiEvent) -> None:
            self._accepted[f"{flag}_{side}"] = boxes[side].value
            setter(side, boxes[side].value)

        return apply

    def _add_gizmo_handles(self) -> dict[ArmSide, viser.TransformControlsHandle]:
        """One drag handle per hand, at the gripper; the gizmo source gets the handle pose in the base frame."""
        state = self.loop.robot_state()
        T_base_world = np.linalg.inv(self.T_world_base)
        handles = {}
        for side, arm in state.arms.items():
            T = self.T_world_base @ arm.T_base_ee
            handle = self.server.scene.add_transform_controls(
                f"/world/gizmo_{side}", scale=0.15, position=T[:3, 3], wxyz=(1.0, 0.0, 0.0, 0.0)
            )
            accepted = {"position": T[:3, 3].copy(), "wxyz": np.array([1.0, 0.0, 0.0, 0.0])}

            def on_move(
                event: viser.TransformControlsEvent,
                s: ArmSide = side,
                h: viser.TransformControlsHandle = handle,
                last: dict[str, np.ndarray] = accepted,
            ) -> None:
                if event.client is None:
                    return
                if not self.access.may_control(event.client.client_id):
                    h.position, h.wxyz = last["position"], last["wxyz"]  # undo the intruder's drag for everyone
                    self._refuse(event.client.client_id)
                    return
                last["position"], last["wxyz"] = np.asarray(h.position), np.asarray(h.wxyz)
                T_world_handle = transform_from_pos_quat_wxyz(last["position"], last["wxyz"])
                T_base_handle = T_base_world @ T_world_handle
                self.gizmo.set_hand_target(s, T_base_handle[:3, 3], quat_wxyz_from_matrix(T_base_handle[:3, :3]))

            handle.on_update(on_move)
            T_base_start = T_base_world @ transform_from_pos_quat_wxyz(accepted["position"], accepted["wxyz"])
            self.gizmo.set_hand_target(side, T_base_start[:3, 3], quat_wxyz_from_matrix(T_base_start[:3, :3]))
            handles[side] = handle
        return handles

    # -- redraw -------------------------------------------------------------------------------------------
    def _redraw_forever(self) -> None:
        period = 1.0 / self.config.redraw_hz
        seen = {"snapshot": 0, "head": 0, "wrist": 0}
        next_time = time.monotonic()
        while not self._stop.is_set():
            try:
                self._redraw(seen)
            except Exception as exc:  # a drawing bug must not kill the console silently
                self.panels.status.content = f"console redraw failed: {exc!r}"
            next_time += period
            self._stop.wait(max(0.0, next_time - time.monotonic()))

    def _redraw(self, seen: dict[str, int]) -> None:
        self._redraw_status()  # first and on its own: a sensor failure must not freeze the safety display
        if self.trial_panel is not None:
            self.trial_panel.redraw()
        snapshot, version = self.snapshots.get()
        with self.server.atomic():
            if snapshot is not None and version != seen["snapshot"]:
                seen["snapshot"] = version
                self.robot_view.update(snapshot)
                self.objects_view.update(snapshot)
            self.operator_view.update(self.loop.last_frame())
            if self.rig is not None:
                self._redraw_sensors(seen)

    def _redraw_status(self) -> None:
        status = self.loop.status()
        alive, error = self.loop.health()
        p = self.panels
        latched = status is not None and status.estop
        p.reset_estop.disabled = not latched
        p.estop.label = "E-STOP LATCHED" if latched else "E-STOP"
        extra = {
            "recording": self._recording_status(),
            "console frames sent": f"cloud {self._frames_sent['cloud']}, wrist {self._frames_sent['wrist']}",
            "refused console handshakes (foreign Origin)": str(rejected_handshakes()),
        }
        text = status_markdown(status, self.access.holder, extra)
        if error is not None or not alive:
            text = f"**CONTROL LOOP {'DOWN' if not alive else 'FAULT'}**: {error or 'not running'}\n\n{text}"
        p.status.content = text

    def _recording_status(self) -> str:
        if self.recording is None:
            return "not available"
        stats = self.recording.recorder.stats()
        error = self.recording.recorder.error
        state = (
            f"ON ({sum(stats.written.values())} written, {stats.messages_dropped} dropped)"
            if stats.recording
            else "off"
        )
        note = f"; {self._recording_note}" if self._recording_note else ""
        return f"{state}{note}" + (f"; ERROR: {error}" if error is not None else "")

    def _redraw_sensors(self, seen: dict[str, int]) -> None:
        assert self.rig is not None
        heads, wrists = self.rig.frame_counts()
        want_head, want_wrist = heads != seen["head"], wrists != seen["wrist"]
        if not (want_head or want_wrist):
            return
        max_points = CLOUD_DENSITIES[self.panels.cloud_density.value]
        frame = self.rig.latest_frame(head=want_head, wrists=want_wrist, max_points=max_points, with_depth=False)
        if frame is None:
            return
        if want_head and frame.head_cloud is not None:
            seen["head"] = heads
            self.cloud_view.update(frame.head_cloud, max_points)
            self._frames_sent["cloud"] += 1
        if want_wrist and frame.wrist_rgb:
            seen["wrist"] = wrists
            for side, image in frame.wrist_rgb.items():
                self.panels.wrist[side].image = image
            self._frames_sent["wrist"] += 1
