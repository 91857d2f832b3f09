"""Play recorded ``OperatorFrame``s (from an MCAP demonstration) back as a live source, at their timing.

Unlike the CSV replay, a recording made here carries real buttons (deadman, trigger) and hand joints, so
frames are replayed as they were, only re-stamped with the current time so the safety gate judges their
age like a live stream's.
"""

from __future__ import annotations

import bisect
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import replace

from teleop_studio.errors import TeleopError
from teleop_studio.operators.source import OperatorSource
from teleop_studio.types import OperatorFrame


class RecordedFramesSource(OperatorSource):
    """``latest()`` is the recorded frame due at the elapsed time since the first read."""

    name = "replay"

    def __init__(
        self, frames: Sequence[OperatorFrame], *, clock: Callable[[], float] = time.monotonic, loop: bool = False
    ):
        if not frames:
            raise TeleopError("the recording holds no operator frames; record with an operator connected")
        t0 = frames[0].t_s
        self._offsets = [f.t_s - t0 for f in frames]
        if any(b < a for a, b in zip(self._offsets, self._offsets[1:])):
            raise TeleopError("recorded operator frames are not in time order; the file may be corrupt")
        self.frames, self.clock, self.loop = list(frames), clock, loop
        self._lock = threading.Lock()
        self._start: float | None = None
        self._shown: tuple[int, int, OperatorFrame] | None = None  # (cycle, index, re-stamped frame)

    @property
    def duration_s(self) -> float:
        return self._offsets[-1]

    def latest(self) -> OperatorFrame | None:
        now = self.clock()
        with self._lock:
            if self._start is None:
                self._start = now
            elapsed = now - self._start
            period = self.duration_s + (self._offsets[1] if len(self._offsets) > 1 else 0.01)
            cycle = int(elapsed // period) if self.loop else 0
            position = elapsed - cycle * period if self.loop else min(elapsed, self.duration_s)
            index = bisect.bisect_right(self._offsets, position) - 1
            if self._shown is not None and self._shown[:2] == (cycle, index):
                return self._shown[2]  # the same sample keeps its stamp, so it ages (and goes stale) honestly
            frame = replace(self.frames[index], t_s=now, source="replay")
            self._shown = (cycle, index, frame)
            return frame
