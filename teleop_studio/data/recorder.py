"""``Recorder``: records a live session from a writer thread so the control loop never waits on the disk.

``offer_*`` methods are thread-safe and never block: they drop the sample (and count it) when the bounded queue
is full or when a rate-limited stream offers faster than its rate. JPEG encoding, cloud packing, compression and
the file writes all happen on the writer thread. Offered arrays are not copied: hand over arrays that nobody
mutates afterwards (the sensors and the loop produce fresh arrays per sample).
A disk failure stops the writing, keeps accepting (and dropping) offers and is reported by ``error``.
"""

from __future__ import annotations

import queue
import threading
import time
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from teleop_studio.control.safety_gate import GateDecision
from teleop_studio.data.recording import DemoWriter, RecordingError, RecordingMetadata, WriterConfig
from teleop_studio.types import ArmCommand, OperatorFrame, PointCloud, RobotState

Side = Literal["left", "right"]
_STOP = object()


@dataclass(frozen=True)
class RecorderConfig:
    queue_size: int = 1024
    cloud_rate_hz: float = 20.0  # offers above these rates are decimated
    wrist_rate_hz: float = 25.0
    writer: WriterConfig = WriterConfig()

    def __post_init__(self) -> None:
        if self.queue_size < 1:
            raise RecordingError(f"RecorderConfig.queue_size must be >= 1, got {self.queue_size!r}")
        for name in ("cloud_rate_hz", "wrist_rate_hz"):
            if not getattr(self, name) > 0:
                raise RecordingError(f"RecorderConfig.{name} must be > 0 Hz, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class RecorderStats:
    path: Path | None
    recording: bool
    offered: dict[str, int]
    written: dict[str, int]
    dropped_queue_full: dict[str, int]
    decimated: dict[str, int]
    queue_depth: int
    writer_cpu_s: float  # time.thread_time() of the writer thread, since start()
    error: str | None

    @property
    def messages_dropped(self) -> int:
        return sum(self.dropped_queue_full.values())


class _Decimator:
    """Keeps a stream at ``rate_hz`` on average by accepting the first sample at or after each due time.

    A sample up to half a period early still counts: a camera that delivers *at* the target rate, with
    jitter, must keep every frame, not lose the ones that arrive a millisecond before they are due.
    """

    def __init__(self, rate_hz: float):
        self.period_s = 1.0 / rate_hz
        self.slack_s = 0.5 * self.period_s
        self.next_due_s = -float("inf")

    def accept(self, t_s: float) -> bool:
        if t_s < self.next_due_s - self.slack_s:
            return False
        behind = t_s - self.next_due_s > self.period_s  # first sample, or a gap: resync instead of bursting
        self.next_due_s = (t_s if behind else self.next_due_s) + self.period_s
        return True


class Recorder:
    """One recording at a time: ``start(path, metadata)`` ... ``offer_*`` ... ``stop()``."""

    def __init__(self, joint_names: Mapping[Side, tuple[str, ...]], config: RecorderConfig | None = None):
        self.config = config or RecorderConfig()
        self._joint_names = dict(joint_names)
        self._lock = threading.Lock()
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=self.config.queue_size)
        self._thread: threading.Thread | None = None
        self._writer: DemoWriter | None = None
        self._path: Path | None = None
        self._error: RecordingError | None = None
        self._writer_cpu_s = 0.0
        self._reset_counters()

    def _reset_counters(self) -> None:
        self._offered: Counter[str] = Counter()
        self._written: Counter[str] = Counter()
        self._dropped: Counter[str] = Counter()
        self._decimated: Counter[str] = Counter()
        self._decimators = {
            "cloud": _Decimator(self.config.cloud_rate_hz),
            "wrist_left": _Decimator(self.config.wrist_rate_hz),
            "wrist_right": _Decimator(self.config.wrist_rate_hz),
        }

    # -- lifecycle (console thread) ---------------------------------------------------------------------------
    @property
    def recording(self) -> bool:
        return self._thread is not None

    @property
    def error(self) -> RecordingError | None:
        return self._error

    def start(self, path: str | Path, metadata: RecordingMetadata, *, stream: Any = None) -> None:
        """Open ``path`` (raises ``RecordingError`` if it cannot) and start the writer thread."""
        if self._thread is not None:
            raise RecordingError(f"already recording to {self._path}; stop() it before starting another")
        writer = DemoWriter(path, metadata, self._joint_names, self.config.writer, stream=stream)
        with self._lock:
            self._reset_counters()
            self._writer, self._path, self._error, self._writer_cpu_s = writer, Path(path), None, 0.0
            self._queue = queue.Queue(maxsize=self.config.queue_size)
        self._thread = threading.Thread(target=self._run, args=(writer, self._queue), name="recorder", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 10.0) -> RecorderStats:
        """Write what is queued, close the file and return the final counts; a no-op when not recording."""
        thread, q = self._thread, self._queue
        if thread is None:
            return self.stats()
        while True:  # the sentinel must get in even when the queue is full; the writer is draining it
            try:
                q.put(_STOP, timeout=0.1)
                break
            except queue.Full:
                if not thread.is_alive():
                    break
        thread.join(timeout_s)
        if thread.is_alive():
            raise RecordingError(
                f"the recorder did not finish writing {self._path} within {timeout_s} s; "
                "the disk may be very slow: wait and call stop() again"
            )
        self._thread = None
        return self.stats()

    def stats(self) -> RecorderStats:
        with self._lock:
            return RecorderStats(
                path=self._path,
                recording=self._thread is not None,
                offered=dict(self._offered),
                written=dict(self._written),
                dropped_queue_full=dict(self._dropped),
                decimated=dict(self._decimated),
                queue_depth=self._queue.qsize(),
                writer_cpu_s=self._writer_cpu_s,
                error=None if self._error is None else str(self._error),
            )

    # -- offers (any thread, never block) ---------------------------------------------------------------------
    def _offer(self, kind: str, item: tuple[Any, ...], t_s: float, decimator: str | None = None) -> bool:
        with self._lock:
            if self._thread is None:
                return False
            self._offered[kind] += 1
            if decimator is not None and not self._decimators[decimator].accept(t_s):
                self._decimated[kind] += 1
                return False
            if self._error is not None:
                self._dropped[kind] += 1
                return False
            try:
                self._queue.put_nowait((kind, *item))
            except queue.Full:
                self._dropped[kind] += 1
                return False
            return True

    def offer_operator_frame(self, frame: OperatorFrame) -> bool:
        return self._offer("operator", (frame,), frame.t_s)

    def offer_command(self, cmd: ArmCommand, t_s: float) -> bool:
        return self._offer("command", (cmd, t_s), t_s)

    def offer_robot_state(self, state: RobotState, t_s: float) -> bool:
        return self._offer("state", (state, t_s), t_s)

    def offer_gate(self, decision: GateDecision, t_s: float) -> bool:
        return self._offer("gate", (decision, t_s), t_s)

    def offer_cloud(self, cloud: PointCloud, t_s: float) -> bool:
        return self._offer("cloud", (cloud, t_s), t_s, decimator="cloud")

    def offer_wrist_image(self, side: Side, rgb: np.ndarray, t_s: float) -> bool:
        return self._offer("wrist", (side, rgb, t_s), t_s, decimator=f"wrist_{side}")

    def offer_event(self, name: str, t_s: float, **fields: object) -> bool:
        return self._offer("event", (name, t_s, fields), t_s)

    # -- writer thread ----------------------------------------------------------------------------------------
    def _run(self, writer: DemoWriter, q: queue.Queue[Any]) -> None:
        cpu0 = time.thread_time()
        idle_wait_s = (writer.config.flush_every_s or 1.0) / 2
        try:
            while True:
                try:
                    item = q.get(timeout=idle_wait_s)
                except queue.Empty:
                    self._write_safely(writer, writer.maybe_flush)
                    continue
                if item is _STOP:
                    break
                if self._error is None:
                    self._write_safely(writer, lambda item=item: self._write(writer, item))
                    if self._error is None:
                        with self._lock:
                            self._written[item[0]] += 1
                with self._lock:
                    self._writer_cpu_s = time.thread_time() - cpu0
            self._write_safely(writer, writer.close)
        finally:
            if self._error is not None:
                writer.close()  # already failed: closes the file handle without raising again
            with self._lock:
                self._writer_cpu_s = time.thread_time() - cpu0

    def _write_safely(self, writer: DemoWriter, fn: Any) -> None:
        if self._error is not None:
            return
        try:
            fn()
        except RecordingError as exc:
            with self._lock:
                self._error = exc

    @staticmethod
    def _write(writer: DemoWriter, item: tuple[Any, ...]) -> None:
        kind, *args = item
        if kind == "operator":
            writer.write_operator_frame(*args)
        elif kind == "command":
            writer.write_command(*args)
        elif kind == "state":
            writer.write_robot_state(*args)
        elif kind == "gate":
            writer.write_gate(*args)
        elif kind == "cloud":
            writer.write_cloud(*args)
        elif kind == "wrist":
            writer.write_wrist_image(*args)
        elif kind == "event":
            name, t_s, fields = args
            writer.write_event(name, t_s, **fields)
        else:  # pragma: no cover - only _offer enqueues, with the kinds above
            raise AssertionError(kind)
