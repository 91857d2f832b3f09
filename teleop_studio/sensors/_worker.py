"""The renderer process: reads the newest snapshot from shared memory, renders, writes frames back.

Runs under the ``spawn`` start method, so it owns a fresh EGL context and never inherits the parent's
pybullet or torch state. Scheduling is earliest-deadline-first between the head and the wrist pair; a
stream that falls more than 0.1 s behind drops frames (``drop_late``) rather than bursting, unless the
benchmark asks it to keep the backlog so that overload shows up as proportional rates.
"""

from __future__ import annotations

import os
import time
import traceback
from dataclasses import dataclass
from multiprocessing.connection import Connection

from teleop_studio.sensors._backend import RendererBackend
from teleop_studio.sensors._kinect import KinectModel
from teleop_studio.types import ObjectSpec

# A stream may run this far behind its schedule and catch up (so jitter does not cost average rate); beyond
# it, frames are dropped instead of bursting stale renders.
_MAX_LAG_S = 0.1


@dataclass(frozen=True)
class WorkerConfig:
    backend: RendererBackend
    mesh_ratio: float
    coarse_mesh_ratio: float
    objects: tuple[ObjectSpec, ...]
    joint_names: tuple[str, ...]
    kinect: KinectModel
    seed: int
    llvmpipe_threads: int
    shm_name: str
    niceness: int = 0


@dataclass
class _Stream:
    period_s: float = 0.0
    due_s: float = float("inf")
    last_snapshot_seq: int = 0  # 0 = nothing published yet: never render the zeroed slot


def worker_main(config: WorkerConfig, conn: Connection) -> None:
    """Process entry point. Exits when told to, or as soon as the parent's end of the pipe closes."""
    # llvmpipe reads this when the GL driver loads; on 2 cores, 2 raster threads beat 1 even with physics running.
    os.environ["LP_NUM_THREADS"] = str(config.llvmpipe_threads)
    if config.niceness:
        os.nice(config.niceness)  # physics first: a late sensor frame is harmless, a late physics step is not
    try:
        from teleop_studio.sensors._frames import FrameWriter

        writer = FrameWriter(config)
    except Exception as exc:  # report any start-up failure to the parent instead of dying silently
        conn.send(("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=4)}"))
        return
    conn.send(("ready", writer.backend, writer.fallback_reason))
    try:
        _serve(writer, conn)
    except (EOFError, BrokenPipeError, KeyboardInterrupt):
        pass
    finally:
        writer.close()


def _serve(writer, conn: Connection) -> None:
    head, wrist = _Stream(), _Stream()
    drop_late = True
    while True:
        now = time.monotonic()
        next_due = min(head.due_s, wrist.due_s)
        if conn.poll(max(0.0, next_due - now) if next_due != float("inf") else None):
            message = conn.recv()
            kind = message[0]
            if kind == "stop":
                return
            if kind == "stream":
                _, head_hz, wrist_hz, drop_late = message
                now = time.monotonic()
                for stream, hz in ((head, head_hz), (wrist, wrist_hz)):
                    stream.period_s = 1.0 / hz if hz > 0 else 0.0
                    stream.due_s = now if hz > 0 else float("inf")
                conn.send(("ok",))
            else:
                conn.send(_answer(writer, message))
            continue
        now = time.monotonic()
        stream = head if head.due_s <= wrist.due_s else wrist
        if stream.due_s > now:
            continue
        if writer.snapshot_seq() != stream.last_snapshot_seq:  # nothing new: spare the CPU for physics
            stream.last_snapshot_seq = writer.snapshot_seq()
            writer.render_head() if stream is head else writer.render_wrists()
        stream.due_s += stream.period_s
        if drop_late and stream.due_s < time.monotonic() - _MAX_LAG_S:
            stream.due_s = time.monotonic()


def _answer(writer, message: tuple) -> tuple:
    """Handle an on-demand request; a failure goes back to the caller instead of killing the worker."""
    try:
        if message[0] == "render":
            _, do_head, do_wrists = message
            seq_head = writer.render_head() if do_head else -1
            seq_wrist = writer.render_wrists() if do_wrists else -1
            return ("done", seq_head, seq_wrist)
        if message[0] == "clean_depth":
            return ("depth", writer.clean_head_depth(robot_only=message[1]))
        return ("error", f"unknown request {message[0]!r}")
    except Exception as exc:  # the rig raises it as RendererError in the caller's process
        return ("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=4)}")
