"""Where operator frames come from, with latest-sample semantics.

The control loop must never wait on a browser, a file or a GUI: it asks ``latest()`` once per tick and gets
the newest frame (or ``None``), never a queue. Producers living in other threads (the WebSocket handler,
viser callbacks, a replay thread) write into a :class:`LatestFrameSlot`; an older frame is simply
overwritten, because a teleoperation command built from a stale pose is worse than a skipped one.
"""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections.abc import Callable

from teleop_studio.types import OperatorFrame


class LatestFrameSlot:
    """One lock-guarded frame: writers overwrite, readers take the newest without blocking on I/O.

    ``wait_new`` lets a real-time loop sleep until its next deadline *or* a new frame, whichever comes
    first, so a fresh sample is turned into a command at once instead of waiting up to one tick.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._new = threading.Event()
        self._frame: OperatorFrame | None = None
        self._writes = 0
        self._tap: Callable[[OperatorFrame], None] | None = None

    def put(self, frame: OperatorFrame) -> None:
        with self._lock:
            self._frame = frame
            self._writes += 1
            tap = self._tap
        self._new.set()
        if tap is not None:
            tap(frame)

    def set_tap(self, tap: Callable[[OperatorFrame], None] | None) -> None:
        """Also hand every frame put to ``tap`` (on the producer's thread; it must not block): the
        recorder sees every sample, including ones a newer sample supersedes before the loop reads it."""
        with self._lock:
            self._tap = tap

    def latest(self) -> OperatorFrame | None:
        with self._lock:
            self._new.clear()
            return self._frame

    def clear(self) -> None:
        with self._lock:
            self._frame = None
            self._new.clear()

    @property
    def writes(self) -> int:
        """How many frames were ever put (a producer's rate can be measured from it)."""
        with self._lock:
            return self._writes

    def wait_new(self, timeout_s: float) -> bool:
        """Block up to ``timeout_s`` for a frame newer than the last ``latest()``; True if one arrived."""
        return self._new.wait(max(0.0, timeout_s))


class OperatorSource(ABC):
    """A producer of :class:`OperatorFrame` s: WebXR, replay, console gizmos, scripted operators."""

    name: str = "source"

    @abstractmethod
    def latest(self) -> OperatorFrame | None:
        """The newest frame, or ``None`` if there has never been one. Must not block."""

    def close(self) -> None:  # noqa: B027 - optional hook: most sources own nothing to release
        """Release threads, files or sockets; the default source owns none."""

    def wait_new(self, timeout_s: float) -> bool:
        """Sleep up to ``timeout_s`` or until a new frame arrives. Sources without a slot just report False
        after the timeout, so the loop falls back to plain fixed-rate polling."""
        threading.Event().wait(max(0.0, timeout_s))
        return False


class SlotSource(OperatorSource):
    """A source fed by whoever holds its slot (the WebXR gateway, a test, a synthetic operator thread)."""

    def __init__(self, name: str = "slot") -> None:
        self.name = name
        self.slot = LatestFrameSlot()

    def latest(self) -> OperatorFrame | None:
        return self.slot.latest()

    def wait_new(self, timeout_s: float) -> bool:
        return self.slot.wait_new(timeout_s)
