"""``teleop-studio serve``: the simulation, the control loop, the sensors, the console and the headset gateway.

Start-up order follows ownership: the world belongs to the control loop's thread; the sensor rig renders
in its own process from snapshots the loop publishes; the console and the gateway only read published
state and send requests. Shutdown runs in reverse, on Ctrl-C or after ``duration_s``.
"""

from __future__ import annotations

import logging
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from teleop_studio import __version__
from teleop_studio.console.access import ControlAccess
from teleop_studio.console.app import Console, ConsoleConfig, RecordingControls
from teleop_studio.control.loop import ControlLoop, LoopConfig
from teleop_studio.control.status import LoopStatus
from teleop_studio.data import Recorder, RecorderConfig, RecorderStats, RecordingMetadata, WriterConfig
from teleop_studio.errors import TeleopError
from teleop_studio.latest import LatestValue
from teleop_studio.live_trials import LiveTrials
from teleop_studio.models.registry import RETARGETERS, make_retargeter
from teleop_studio.operators.gizmo import GizmoSource
from teleop_studio.operators.replay import ReplaySource, load_vr_tracking_csv
from teleop_studio.operators.source import OperatorSource, SlotSource
from teleop_studio.operators.webxr_gateway import HeadsetStatus, WebXRGateway, WebXRGatewayConfig
from teleop_studio.robot.description import ARM_SIDES
from teleop_studio.sensors import SensorRig, SensorRigConfig
from teleop_studio.sim.scenes import SceneName
from teleop_studio.sim.world import SimWorld
from teleop_studio.types import OperatorFrame, SensorSnapshot

SNAPSHOT_HZ = 60.0
RECORDED_CLOUD_POINTS = 30_000  # every k-th point of the ~280k: a tenth of the bytes, same coverage


@dataclass(frozen=True)
class ServeConfig:
    """Start the simulation, the control loop, the sensors, the console and the headset gateway."""

    scene: SceneName = "pick_and_place"
    retargeter: str = "deep"  # the shipped deep correspondence model; "ik" is the clutch + IK baseline
    model_dir: Path | None = None  # correspondence model files (<kind>_<arm>.pt/.joblib); default: the shipped ones
    source: Literal["webxr", "gizmo", "replay"] = "webxr"
    host: str = "127.0.0.1"
    console_port: int = 8080
    headset_port: int = 8443
    tls: bool = False  # serve the headset page over HTTPS (needed for a headset on the LAN, not for adb reverse)
    replay: Path | None = None  # a vr_tracking CSV recording offered as the 'replay' source
    sensors: bool = True
    control_hz: float = 120.0
    duration_s: float | None = None  # run this long then exit (tests); None = until Ctrl-C
    backend: Literal["auto", "egl", "pybullet"] = "auto"
    extra_origins: tuple[str, ...] = field(default_factory=tuple)
    record: Path | None = None  # record the whole session to this MCAP file (the console can start one too)
    record_dir: Path = Path("recordings")  # where the console's record button writes

    def __post_init__(self) -> None:
        if self.source == "replay" and self.replay is None:
            raise TeleopError("--source replay needs --replay FILE (a vr_tracking CSV recording)")
        if self.retargeter not in RETARGETERS:
            raise TeleopError(f"unknown retargeter {self.retargeter!r}; choose one of {sorted(RETARGETERS)}")
        if not 90.0 <= self.control_hz <= 240.0:
            raise TeleopError(f"control_hz {self.control_hz} is outside 90..240 (physics runs at 240 Hz)")


class Studio:
    """Everything ``serve`` runs, built and torn down in one place."""

    def __init__(
        self,
        config: ServeConfig,
        extra_sources: dict[str, OperatorSource] | None = None,
        initial_source: str | None = None,
    ):
        sys.setswitchinterval(0.001)  # 5 ms default GIL slices would add up to 5 ms of input latency
        self.config = config
        self.rig: SensorRig | None = None
        self.world = SimWorld(config.scene)
        try:
            self._build(config, extra_sources or {}, initial_source or config.source)
        except BaseException:
            self.close()  # a failed start must not leave a renderer process, a port or a pybullet client behind
            raise

    def _build(self, config: ServeConfig, extra_sources: dict[str, OperatorSource], initial_source: str) -> None:
        """Cheap, checkable parts first; the renderer process and the console's port last."""
        self.snapshots: LatestValue[SensorSnapshot] = LatestValue()
        # lz4, not zstd: ~25 MB/s of clouds and images must not take the CPU the cameras and the loop need.
        # The wrist cameras already stream at 25 Hz: thin only above that, never the camera's own frames.
        recorder_config = RecorderConfig(wrist_rate_hz=40.0, writer=WriterConfig(compression="lz4"))
        self.recorder = Recorder({s: self.world.description.arm(s).joint_names for s in ARM_SIDES}, recorder_config)
        self._sensor_feed: threading.Thread | None = None
        self._sensor_feed_stop = threading.Event()
        self.gizmo = GizmoSource()
        self.gateway = WebXRGateway(
            WebXRGatewayConfig(
                host=config.host, port=config.headset_port, tls=config.tls, extra_origins=config.extra_origins
            ),
            status_provider=self._headset_status,
        )
        self.sources: dict[str, OperatorSource] = {"webxr": self.gateway, "gizmo": self.gizmo}
        if config.replay is not None:
            self.sources["replay"] = ReplaySource(load_vr_tracking_csv(config.replay), loop=True)
        for name, source in extra_sources.items():
            self.add_source(name, source)
        self.gateway.slot.set_tap(self._on_slot_frame)
        if initial_source not in self.sources:  # checked in ServeConfig too; kept for configs built by hand
            raise TeleopError(f"source {initial_source!r} is not available; available: {sorted(self.sources)}")
        self._ticks_per_snapshot = max(1, round(config.control_hz / SNAPSHOT_HZ))
        self.loop = ControlLoop(
            self.world,
            self.sources[initial_source],
            make_retargeter(config.retargeter, config.model_dir),
            LoopConfig(rate_hz=config.control_hz),
            on_tick=self._on_tick,
            on_frame=self._on_frame,
        )
        # Live trials need the pick-and-place scene's box and zone B; other scenes have none.
        has_task = self.world.scene.target_object is not None and self.world.scene.target_zone is not None
        self.trials: LiveTrials | None = LiveTrials(self.world, self.loop, self.recorder) if has_task else None
        self.loop.tick()  # a first status and state before anyone reads them
        self.access = ControlAccess(self.gateway.token)
        if config.sensors:
            # Niceness 5: on a 2-core machine the control loop must win the CPU over rendering.
            rig_config = SensorRigConfig(backend=config.backend, worker_niceness=5)
            self.rig = SensorRig(self.world.scene.objects, rig_config).start()
            self.rig.start_streaming()
        self.console = Console(
            ConsoleConfig(host=config.host, port=config.console_port, model_dir=config.model_dir),
            self.world.scene,
            self.world.T_world_base,
            self.loop,
            self.sources,
            self.gizmo,
            self.snapshots,
            self.rig,
            self.access,
            recording=RecordingControls(self.start_recording, self.stop_recording, self.recorder),
            trials=self.trials,
        )

    def _on_tick(self, status: LoopStatus) -> None:
        """Runs on the loop thread (the world's owner): referee a live trial, record this tick, share the state
        at SNAPSHOT_HZ."""
        if self.trials is not None:
            self.trials.on_tick(status)
        if self.recorder.recording:
            self._record_tick()
        if status.tick % self._ticks_per_snapshot:
            return
        snapshot = self.world.sensor_snapshot()
        self.snapshots.put(snapshot)
        if self.rig is not None:
            self.rig.publish(snapshot)

    def _record_tick(self) -> None:
        """Offer this tick to the recorder; ``offer_*`` never blocks (a full queue drops and counts)."""
        now = time.monotonic()  # the clock of OperatorFrame.t_s, so all streams share one time base
        self.recorder.offer_robot_state(self.loop.robot_state(), now)
        for decision in self.loop.last_decisions().values():
            self.recorder.offer_gate(decision, now)
            self.recorder.offer_command(decision.command, now)

    def add_source(self, name: str, source: OperatorSource) -> None:
        """Offer another operator source in the console; a slot-fed one is recorded at its slot."""
        self.sources[name] = source
        if isinstance(source, SlotSource):
            source.slot.set_tap(self._on_slot_frame)

    def _slot_fed(self, source: OperatorSource) -> bool:
        return source is self.gateway or isinstance(source, SlotSource)

    def _on_slot_frame(self, frame: OperatorFrame) -> None:
        """Streamed sources (the headset, anything fed through a slot) are recorded as they arrive, so a
        sample superseded before the loop reads it is still in the demonstration."""
        if self.recorder.recording and self._slot_fed(self.loop.source):
            self.recorder.offer_operator_frame(frame)

    def _on_frame(self, frame: OperatorFrame) -> None:
        """Generated sources (gizmos, replays) make a frame per read: record what the loop read."""
        if self.recorder.recording and not self._slot_fed(self.loop.source):
            self.recorder.offer_operator_frame(frame)

    def start_recording(self, path: Path | None = None, operator_id: str = "") -> Path:
        """Start a session recording (one MCAP file); raises ``RecordingError`` with the cause if it cannot."""
        if path is None:
            path = self.config.record_dir / time.strftime("session_%Y%m%d_%H%M%S.mcap")
        status = self.loop.status()
        metadata = RecordingMetadata(
            scene=self.config.scene,
            retargeter=status.retargeter if status else self.config.retargeter,
            model_version=__version__,
            seed=0,
            operator_id=operator_id,
            params={
                "source": status.source if status else self.config.source,
                "control_hz": str(self.config.control_hz),
            },
        )
        self.recorder.start(path, metadata)
        self.recorder.offer_event("recording_started", time.monotonic(), path=str(path))
        if self.rig is not None:
            self._sensor_feed_stop.clear()
            self._sensor_feed = threading.Thread(target=self._feed_sensors_to_recorder, daemon=True)
            self._sensor_feed.start()
        return Path(path)

    def stop_recording(self) -> RecorderStats:
        self._sensor_feed_stop.set()
        if self._sensor_feed is not None:
            self._sensor_feed.join(2.0)
            self._sensor_feed = None
        return self.recorder.stop()

    def _feed_sensors_to_recorder(self) -> None:
        """Copy each new sensor frame out of shared memory for the recorder (its own thread: the console's
        20 Hz redraw would cap the 25 Hz wrist cameras). The recorder keeps the cloud at ~20 Hz."""
        assert self.rig is not None
        seen = self.rig.frame_counts()
        while not self._sensor_feed_stop.wait(0.01):
            heads, wrists = self.rig.frame_counts()
            new_head, new_wrist = heads != seen[0], wrists != seen[1]
            if not (new_head or new_wrist):
                continue
            seen = (heads, wrists)
            frame = self.rig.latest_frame(new_head, new_wrist, max_points=RECORDED_CLOUD_POINTS, with_depth=False)
            if frame is None:
                continue
            now = time.monotonic()
            if new_head and frame.head_cloud is not None:
                self.recorder.offer_cloud(frame.head_cloud, now)
            for side, rgb in frame.wrist_rgb.items():
                self.recorder.offer_wrist_image(side, rgb, now)  # type: ignore[arg-type]

    def _headset_status(self) -> HeadsetStatus:
        status = self.loop.status()
        if status is None:
            return HeadsetStatus(False, False, "control loop starting")
        holds = [f"{s}: {a.reason}" for s, a in status.arms.items() if a.status != "active"]
        deadman = any(a.deadman_held for a in status.arms.values())
        return HeadsetStatus(deadman, status.estop, "; ".join(holds) or None)

    def start(self) -> Studio:
        self.gateway.start()
        self.loop.start()
        self.console.start()
        return self

    def close(self) -> None:
        """Stop everything that was started, in reverse order; safe on a partly built studio."""
        stops = [getattr(getattr(self, name, None), "stop", None) for name in ("console", "loop")]
        stops.append(getattr(getattr(self, "gateway", None), "close", None))
        for stop in stops:
            if stop is None:
                continue
            try:
                stop()
            except Exception as exc:  # keep shutting the rest down; say what failed
                print(f"teleop-studio: shutdown: {stop.__qualname__} failed: {exc!r}", file=sys.stderr)
        recorder = getattr(self, "recorder", None)
        if recorder is not None and recorder.recording:
            stats = self.stop_recording()
            print(f"recording saved: {stats.path} ({sum(stats.written.values())} messages)", flush=True)
        if self.rig is not None:
            self.rig.close()
        loop = getattr(self, "loop", None)
        if loop is not None and loop.thread_alive():
            print("teleop-studio: shutdown: the control loop did not stop; leaving pybullet open", file=sys.stderr)
            return
        self.world.close()

    def banner(self) -> str:
        console = f"http://{self.config.host}:{self.console.port}"
        lines = [
            "Teleop Studio is running.",
            f"  console:      {console}",
            *[f"  headset page: {url}" for url in self.gateway.headset_urls],
            f"  control token (console 'Take control'): {self.gateway.token}",
            f"  Quest over USB: adb reverse tcp:{self.gateway.port} tcp:{self.gateway.port}, then open the URL above",
            "Ctrl-C stops everything.",
        ]
        return "\n".join(lines)


def serve(
    config: ServeConfig, extra_sources: dict[str, OperatorSource] | None = None, initial_source: str | None = None
) -> None:
    # Trial outcomes, model builds and recorder problems are logged; show them in the terminal that ran serve.
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    studio = Studio(config, extra_sources, initial_source).start()
    if config.record is not None:
        print(f"recording to {studio.start_recording(config.record)}", flush=True)
    print(studio.banner(), flush=True)
    done = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: done.set())
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    try:
        done.wait(config.duration_s)
    finally:
        signal.signal(signal.SIGINT, previous)
        print("stopping...", flush=True)
        studio.close()
        print("stopped.", flush=True)
