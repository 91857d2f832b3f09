"""``SensorRig``: the robot's cameras rendered in a worker process, fed and read through shared memory.

Physics owns the main process; rendering would steal its frame budget (and a GL context does not mix with
pybullet's), so it lives in a spawned worker. ``publish`` only writes the newest snapshot into shared memory
and never waits; the worker renders whatever is newest when a frame is due (latest-snapshot semantics).
"""

from __future__ import annotations

import multiprocessing as mp
import time
import weakref
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from multiprocessing.connection import Connection
from typing import TypeVar

import numpy as np

from teleop_studio.errors import RendererError
from teleop_studio.robot.description import ARM_SIDES, load_baxter
from teleop_studio.sensors._backend import BACKENDS, RendererBackend, warn_fallback
from teleop_studio.sensors._kinect import KinectModel
from teleop_studio.sensors._layout import HEAD_STAGES, SLOTS, WRIST_STAGES, layout, pack_snapshot
from teleop_studio.sensors._meshes import DEFAULT_COARSE_MESH_RATIO, DEFAULT_MESH_RATIO
from teleop_studio.sensors._shm import SharedArrays, seqlock_read, seqlock_write
from teleop_studio.sensors._worker import WorkerConfig, worker_main
from teleop_studio.types import ObjectSpec, PointCloud, SensorFrame, SensorSnapshot

T = TypeVar("T")


@dataclass(frozen=True)
class SensorRigConfig:
    """How the rig renders. Rates are the streaming targets; ``render`` ignores them."""

    backend: RendererBackend = "auto"
    mesh_ratio: float = DEFAULT_MESH_RATIO  # head (depth) view
    wrist_mesh_ratio: float = DEFAULT_COARSE_MESH_RATIO  # RGB-only wrist views
    head_hz: float = 30.0
    wrist_hz: float = 25.0
    seed: int = 0
    llvmpipe_threads: int = 2  # measured on 2 cores: 2 gives ~25 % more all-sensor throughput than 1
    worker_niceness: int = 0  # > 0 lowers the renderer's CPU priority below the physics process
    start_timeout_s: float = 120.0
    kinect: KinectModel = field(default_factory=KinectModel)

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise RendererError(f"unknown renderer backend {self.backend!r}; choose one of {list(BACKENDS)}")
        if not (self.head_hz > 0 and self.wrist_hz > 0):
            raise RendererError(f"camera rates must be positive, got head {self.head_hz} Hz, wrist {self.wrist_hz} Hz")
        for name, ratio in (("mesh_ratio", self.mesh_ratio), ("wrist_mesh_ratio", self.wrist_mesh_ratio)):
            if not 0.0 < ratio <= 1.0:
                raise RendererError(f"{name} must be in (0, 1], got {ratio}; 0.15 keeps head depth within ~2.5 mm")
        if self.llvmpipe_threads < 1:
            raise RendererError(f"llvmpipe_threads must be >= 1, got {self.llvmpipe_threads}")


def movable_joint_names(urdf_text: str) -> tuple[str, ...]:
    root = ET.fromstring(urdf_text)
    return tuple(j.get("name", "") for j in root.findall("joint") if j.get("type") not in ("fixed", "floating"))


class SensorRig:
    """Head Kinect (point cloud in the base frame) plus both wrist cameras, rendered off-process.

    Use as a context manager, or call :meth:`start` and :meth:`close`. One thread may :meth:`publish` while
    another reads frames; there must be only one publisher, and :meth:`render` publishes too.
    """

    def __init__(self, objects: Sequence[ObjectSpec], config: SensorRigConfig | None = None):
        self.objects = tuple(objects)
        self.config = config or SensorRigConfig()
        self.joint_names = movable_joint_names(load_baxter().urdf_path.read_text())
        self.backend: str | None = None
        self._process: mp.process.BaseProcess | None = None
        self._conn: Connection | None = None
        self._shm: SharedArrays | None = None
        self._publish_buffer = np.zeros(0)
        self._finalizer = weakref.finalize(self, lambda: None)

    # -- lifecycle -----------------------------------------------------------------------------------------
    def start(self) -> SensorRig:
        if self._process is not None:
            return self
        self._shm = SharedArrays(layout(len(self.joint_names), len(self.objects)))
        self._publish_buffer = np.zeros_like(self._shm["snap"])
        c = self.config
        worker_config = WorkerConfig(
            c.backend,
            c.mesh_ratio,
            c.wrist_mesh_ratio,
            self.objects,
            self.joint_names,
            c.kinect,
            c.seed,
            c.llvmpipe_threads,
            self._shm.name,
            c.worker_niceness,
        )
        ctx = mp.get_context("spawn")
        self._conn, child_conn = ctx.Pipe()
        self._process = ctx.Process(
            target=worker_main, args=(worker_config, child_conn), daemon=True, name="sensor-rig"
        )
        self._process.start()
        child_conn.close()
        # Runs on close(), on garbage collection or at interpreter exit, whichever comes first: a forgotten
        # rig must not leave a renderer process or a /dev/shm segment behind.
        self._finalizer = weakref.finalize(self, partial(_shutdown, self._process, self._conn, self._shm))
        try:
            reply = self._receive(c.start_timeout_s, "start")
        except RendererError:
            self.close()
            raise
        if reply[0] == "error":
            self.close()
            raise RendererError(f"the sensor worker could not start its renderer: {reply[1]}")
        _, self.backend, fallback_reason = reply
        if fallback_reason:
            warn_fallback(fallback_reason)
        return self

    def close(self) -> None:
        """Stop the worker (politely, then by force) and free the shared memory. Safe to call twice."""
        self._finalizer()
        self._process, self._conn, self._shm = None, None, None

    def __enter__(self) -> SensorRig:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    @property
    def worker_pid(self) -> int | None:
        return self._process.pid if self._process is not None else None

    # -- feeding -------------------------------------------------------------------------------------------
    def publish(self, snapshot: SensorSnapshot) -> None:
        """Make ``snapshot`` the newest one; returns in microseconds and never waits for the worker."""
        shm = self._require()
        pack_snapshot(snapshot, self.joint_names, self._publish_buffer)

        def write() -> None:
            shm["snap"][:] = self._publish_buffer

        seqlock_write(shm["snap_seq"], write)

    # -- on demand -----------------------------------------------------------------------------------------
    def render(
        self, snapshot: SensorSnapshot, head: bool = True, wrists: bool = True, timeout_s: float = 30.0
    ) -> SensorFrame:
        """Publish ``snapshot`` and render it now (blocking); returns that frame. For tests and the bench."""
        self.publish(snapshot)
        self._send(("render", head, wrists))
        reply = self._receive(timeout_s, "render")
        if reply[0] != "done":
            raise RendererError(f"the sensor worker failed to render: {reply[1:]}")
        return self.latest_frame(head=head, wrists=wrists) or SensorFrame(snapshot.sim_time_s)

    def clean_head_depth(
        self, snapshot: SensorSnapshot, robot_only: bool = False, timeout_s: float = 30.0
    ) -> np.ndarray:
        """(H, W) float32 head depth before the Kinect model (0 = no hit); ``robot_only`` hides scene and floor."""
        self.publish(snapshot)
        self._send(("clean_depth", robot_only))
        reply = self._receive(timeout_s, "clean_depth")
        if reply[0] != "depth":
            raise RendererError(f"the sensor worker failed to render depth: {reply[1:]}")
        return reply[1]

    # -- streaming -----------------------------------------------------------------------------------------
    def start_streaming(
        self, head_hz: float | None = None, wrist_hz: float | None = None, drop_late: bool = True
    ) -> None:
        """Render continuously at the configured rates from the newest published snapshot.

        ``drop_late=False`` keeps the backlog when overloaded so both streams slow in proportion; the
        benchmark uses it with inflated rates to measure capacity.
        """
        self._send(("stream", head_hz or self.config.head_hz, wrist_hz or self.config.wrist_hz, drop_late))
        self._expect_ok()

    def stop_streaming(self) -> None:
        self._send(("stream", 0.0, 0.0, True))
        self._expect_ok()

    def frame_counts(self) -> tuple[int, int]:
        """(head frames, wrist-pair frames) published so far."""
        shm = self._require()
        return int(shm["head_published"][0]), int(shm["wrist_published"][0])

    def latest_frame(
        self, head: bool = True, wrists: bool = True, max_points: int | None = None, with_depth: bool = True
    ) -> SensorFrame | None:
        """Copy of the newest head and wrist frames (None before the first one).

        ``max_points`` copies every k-th cloud point only, and ``with_depth=False`` skips the depth image:
        the console streams a decimated cloud, and copying 3.5 MB it then throws away holds the GIL for ~2 ms.
        """
        shm = self._require()
        self._check_alive()
        cloud, depth, render_ms, times = None, None, {}, []
        if head and shm["head_published"][0]:
            copy = partial(_copy_head, max_points=max_points, with_depth=with_depth)
            n, head_times, depth, points, colors = _read_latest(shm, "head", copy)
            cloud = PointCloud(points, colors, float(head_times[0]))
            render_ms.update(
                {f"head_{k}" if k == "pose" else k: float(v) for k, v in zip(HEAD_STAGES, head_times[1:], strict=True)}
            )
            times.append(float(head_times[0]))
        rgb: dict[str, np.ndarray] = {}
        if wrists and shm["wrist_published"][0]:
            wrist_times, images = _read_latest(shm, "wrist", _copy_wrists)
            rgb = {side: images[i] for i, side in enumerate(ARM_SIDES)}
            render_ms.update(
                {
                    f"wrist_{k}" if k == "pose" else k: float(v)
                    for k, v in zip(WRIST_STAGES, wrist_times[1:], strict=True)
                }
            )
            times.append(float(wrist_times[0]))
        if not times:
            return None
        return SensorFrame(max(times), cloud, depth, rgb, render_ms)

    # -- plumbing ------------------------------------------------------------------------------------------
    def _require(self) -> SharedArrays:
        if self._shm is None:
            raise RendererError("the sensor rig is not running; use it as a context manager or call start() first")
        return self._shm

    def _check_alive(self) -> None:
        if self._process is None:
            raise RendererError("the sensor rig is not running; call start() first")
        if not self._process.is_alive():
            raise RendererError(
                f"the sensor worker process died (exit code {self._process.exitcode}); close() the rig and "
                "start a new one, and check the worker's stderr for the cause"
            )

    def _send(self, message: tuple) -> None:
        self._check_alive()
        assert self._conn is not None
        try:
            self._conn.send(message)
        except (BrokenPipeError, OSError) as exc:
            raise RendererError(f"lost the sensor worker ({exc}); close() the rig and start a new one") from exc

    def _receive(self, timeout_s: float, what: str) -> tuple:
        assert self._conn is not None and self._process is not None
        deadline = time.monotonic() + timeout_s
        while not self._conn.poll(0.05):
            if not self._process.is_alive():
                raise RendererError(
                    f"the sensor worker died during {what} (exit code {self._process.exitcode}); see its stderr"
                )
            if time.monotonic() > deadline:
                raise RendererError(f"the sensor worker did not answer {what} within {timeout_s:.0f} s")
        try:
            return self._conn.recv()
        except EOFError as exc:
            raise RendererError(f"the sensor worker closed its pipe during {what}; see its stderr") from exc

    def _expect_ok(self) -> None:
        reply = self._receive(10.0, "stream")
        if reply[0] != "ok":
            raise RendererError(f"unexpected reply from the sensor worker: {reply[0]!r}")


def _read_latest(shm: SharedArrays, stream: str, copy: Callable[[SharedArrays, int], T]) -> T:
    """Copy the newest published slot of ``stream``; if the worker laps the reader, take the newer slot."""
    for _ in range(50):
        slot = int(shm[f"{stream}_published"][0]) % SLOTS
        try:
            return seqlock_read(shm[f"{stream}_seq{slot}"], partial(copy, shm, slot), attempts=20)[1]
        except RendererError:
            continue
    raise RendererError(f"could not read a consistent {stream} frame; the sensor worker may be stuck mid-write")


def _copy_wrists(shm: SharedArrays, slot: int):
    return shm[f"wrist_times{slot}"].copy(), np.ascontiguousarray(shm[f"wrist_rgba{slot}"][..., :3])


def _copy_head(shm: SharedArrays, slot: int, max_points: int | None = None, with_depth: bool = True):
    n = int(shm[f"head_meta{slot}"][1])
    step = 1 if max_points is None or n <= max_points else -(-n // max_points)  # ceil division
    return (
        n,
        shm[f"head_times{slot}"].copy(),
        shm[f"head_depth{slot}"].copy() if with_depth else None,
        np.ascontiguousarray(shm[f"head_points{slot}"][:n:step]),
        np.ascontiguousarray(shm[f"head_colors{slot}"][:n:step, :3]),
    )


def _shutdown(process: mp.process.BaseProcess, conn: Connection, shm: SharedArrays) -> None:
    try:
        if process.is_alive():
            conn.send(("stop",))
    except (BrokenPipeError, OSError):
        pass
    process.join(timeout=5.0)
    if process.is_alive():
        process.terminate()
        process.join(timeout=2.0)
    if process.is_alive():
        process.kill()
        process.join(timeout=2.0)
    conn.close()
    shm.close()
