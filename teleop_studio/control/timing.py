"""Named timed sections with rolling median/p99, and a rate counter: the loop's own instrumentation.

Rolling windows (not whole-run histories) so a console shows *current* health and memory stays flat.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LatencyStats:
    median_ms: float
    p99_ms: float
    max_ms: float
    count: int


def latency_stats(samples_s: np.ndarray) -> LatencyStats | None:
    """Median/p99/max of (N,) durations in seconds, in milliseconds; None for no samples."""
    samples_s = np.asarray(samples_s, dtype=np.float64)
    assert samples_s.ndim == 1, samples_s.shape
    if samples_s.size == 0:
        return None
    ms = samples_s * 1e3
    return LatencyStats(float(np.median(ms)), float(np.percentile(ms, 99)), float(ms.max()), int(ms.size))


class StageTimer:
    """Durations of named stages, ``window`` most recent samples each."""

    def __init__(self, clock: Callable[[], float], window: int = 2000):
        self._clock = clock
        self._samples: dict[str, deque[float]] = {}
        self._window = window

    @contextmanager
    def section(self, name: str) -> Iterator[None]:
        start = self._clock()
        try:
            yield
        finally:
            self.record(name, self._clock() - start)

    def record(self, name: str, duration_s: float) -> None:
        self._samples.setdefault(name, deque(maxlen=self._window)).append(duration_s)

    def stats(self, name: str) -> LatencyStats | None:
        return latency_stats(np.array(self._samples.get(name, ())))

    def summary(self) -> dict[str, LatencyStats]:
        out = {}
        for name in self._samples:
            stats = self.stats(name)
            if stats is not None:
                out[name] = stats
        return out

    def samples_s(self, name: str) -> np.ndarray:
        return np.array(self._samples.get(name, ()))


class RateCounter:
    """Events per second over the last ``window_s`` of event times."""

    def __init__(self, window_s: float = 1.0):
        self._times: deque[float] = deque()
        self._window_s = window_s

    def mark(self, t_s: float) -> None:
        self._times.append(t_s)
        while self._times and self._times[0] < t_s - self._window_s:
            self._times.popleft()

    def rate_hz(self, now_s: float) -> float:
        while self._times and self._times[0] < now_s - self._window_s:
            self._times.popleft()
        if len(self._times) < 2:
            return 0.0
        span = self._times[-1] - self._times[0]
        return (len(self._times) - 1) / span if span > 0 else 0.0
