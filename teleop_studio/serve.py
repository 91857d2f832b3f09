"""``teleop-studio serve``: the simulation, the control loop, the sensors, the console and the headset gateway.

Start-up order follows ownership: the world belongs to the control loop's thread; the sensor rig renders
in its own process from snapshots the loop publishes; the console and the gateway only read published
state and send requests. Shutdown runs in reverse, on Ctrl-C or after ``duration_s``.
"""

from __future__ import annotations

import signal
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from teleop_studio.console.access import ControlAccess
from teleop_studio.console.app import Console, ConsoleConfig
from teleop_studio.control.loop import ControlLoop, LoopConfig
from teleop_studio.control.status import LoopStatus
from teleop_studio.errors import TeleopError
from teleop_studio.latest import LatestValue
from teleop_studio.models.registry import RETARGETERS, make_retargeter
from teleop_studio.operators.gizmo import GizmoSource
from teleop_studio.operators.replay import ReplaySource, load_vr_tracking_csv
from teleop_studio.operators.source import OperatorSource
from teleop_studio.operators.webxr_gateway import HeadsetStatus, WebXRGateway, WebXRGatewayConfig
from teleop_studio.sensors import SensorRig, SensorRigConfig
from teleop_studio.sim.scenes import SceneName
from teleop_studio.sim.world import SimWorld
from teleop_studio.types import SensorSnapshot

SNAPSHOT_HZ = 60.0


@dataclass(frozen=True)
class ServeConfig:
    """Start the simulation, the control loop, the sensors, the console and the headset gateway."""

    scene: SceneName = "pick_and_place"
    retargeter: str = "ik"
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

    def __post_init__(self) -> None:
        if self.source == "replay" and self.replay is None:
            raise TeleopError("--source replay needs --replay FILE (a vr_tracking CSV recording)")
        if self.retargeter not in RETARGETERS:
            raise TeleopError(f"unknown retargeter {self.retargeter!r}; choose one of {sorted(RETARGETERS)}")
        if not 90.0 <= self.control_hz <= 240.0:
            raise TeleopError(f"control_hz {self.control_hz} is outside 90..240 (physics runs at 240 Hz)")


class Studio:
    """Everything ``serve`` runs, built and torn down in one place."""

    def __init__(self, config: ServeConfig):
        sys.setswitchinterval(0.001)  # 5 ms default GIL slices would add up to 5 ms of input latency
        self.config = config
        self.rig: SensorRig | None = None
        self.world = SimWorld(config.scene)
        try:
            self._build(config)
        except BaseException:
            self.close()  # a failed start must not leave a renderer process, a port or a pybullet client behind
            raise

    def _build(self, config: ServeConfig) -> None:
        """Cheap, checkable parts first; the renderer process and the console's port last."""
        self.snapshots: LatestValue[SensorSnapshot] = LatestValue()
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
        if config.source not in self.sources:  # checked in ServeConfig too; kept for configs built by hand
            raise TeleopError(f"source {config.source!r} is not available; available: {sorted(self.sources)}")
        self._ticks_per_snapshot = max(1, round(config.control_hz / SNAPSHOT_HZ))
        self.loop = ControlLoop(
            self.world,
            self.sources[config.source],
            make_retargeter(config.retargeter),
            LoopConfig(rate_hz=config.control_hz),
            on_tick=self._publish_snapshot,
        )
        self.loop.tick()  # a first status and state before anyone reads them
        self.access = ControlAccess(self.gateway.token)
        if config.sensors:
            # Niceness 5: on a 2-core machine the control loop must win the CPU over rendering.
            rig_config = SensorRigConfig(backend=config.backend, worker_niceness=5)
            self.rig = SensorRig(self.world.scene.objects, rig_config).start()
            self.rig.start_streaming()
        self.console = Console(
            ConsoleConfig(host=config.host, port=config.console_port),
            self.world.scene,
            self.world.T_world_base,
            self.loop,
            self.sources,
            self.gizmo,
            self.snapshots,
            self.rig,
            self.access,
        )

    def _publish_snapshot(self, status: LoopStatus) -> None:
        """Runs on the loop thread (the world's owner): share the state at SNAPSHOT_HZ."""
        if status.tick % self._ticks_per_snapshot:
            return
        snapshot = self.world.sensor_snapshot()
        self.snapshots.put(snapshot)
        if self.rig is not None:
            self.rig.publish(snapshot)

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


def serve(config: ServeConfig) -> None:
    studio = Studio(config).start()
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
