"""A lock-guarded slot holding the newest value of a stream; readers never wait for writers."""

from __future__ import annotations

import threading
from typing import Generic, TypeVar

T = TypeVar("T")


class LatestValue(Generic[T]):
    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._value: T | None = None
        self._version = 0

    def put(self, value: T) -> None:
        with self._lock:
            self._value = value
            self._version += 1

    def get(self) -> tuple[T | None, int]:
        """The newest value and its version (0 = nothing yet); compare versions to skip repeats."""
        with self._lock:
            return self._value, self._version
