"""Named numpy arrays in one shared-memory block, plus the seqlock that keeps readers from tearing.

Seqlock rule: the writer makes the slot's counter odd, writes, then makes it even; a reader copies and
retries if the counter was odd or changed meanwhile. Writers never wait, which is the point: physics
publishes at 240 Hz and must not stall behind a reader. (Aligned 8-byte stores are atomic and ordered on
x86-64 and, for a single writer, the retry covers the rest.)
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing import shared_memory
from typing import TypeVar

import numpy as np

from teleop_studio.errors import RendererError

T = TypeVar("T")
_ALIGN = 64


@dataclass(frozen=True)
class ArraySpec:
    name: str
    shape: tuple[int, ...]
    dtype: str


class SharedArrays:
    """A dict of numpy views onto one ``SharedMemory`` block; the creator owns (and unlinks) it."""

    def __init__(self, specs: tuple[ArraySpec, ...], name: str | None = None):
        offsets, total = {}, 0
        for spec in specs:
            offsets[spec.name] = total
            nbytes = int(np.prod(spec.shape)) * np.dtype(spec.dtype).itemsize
            total += -(-nbytes // _ALIGN) * _ALIGN
        self.specs = specs
        self._owner = name is None
        self._shm = shared_memory.SharedMemory(name=name, create=self._owner, size=max(total, _ALIGN))
        self.name = self._shm.name
        self.arrays: dict[str, np.ndarray] = {
            s.name: np.ndarray(s.shape, dtype=s.dtype, buffer=self._shm.buf, offset=offsets[s.name]) for s in specs
        }
        if self._owner:
            for a in self.arrays.values():
                a.fill(0)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    def close(self) -> None:
        self.arrays = {}  # views must go before the mapping can close
        with contextlib.suppress(BufferError):  # a caller still holds a view; the mapping dies with the process
            self._shm.close()
        if self._owner:
            with contextlib.suppress(FileNotFoundError):
                self._shm.unlink()


def seqlock_write(counter: np.ndarray, write: Callable[[], None]) -> int:
    """Run ``write`` inside the seqlock of ``counter`` ((1,) int64); return the new even sequence number."""
    counter[0] += 1
    write()
    counter[0] += 1
    return int(counter[0])


def seqlock_read(counter: np.ndarray, read: Callable[[], T], attempts: int = 2000) -> tuple[int, T]:
    """Copy a consistent value with ``read``; returns (sequence, value). Raises if the writer never settles."""
    for _ in range(attempts):
        before = int(counter[0])
        if before % 2 == 0:
            value = read()
            if int(counter[0]) == before:
                return before, value
        time.sleep(0.0002)  # a frame write takes a few ms; spinning would only steal the writer's core
    raise RendererError("shared-memory slot kept changing while being read; the renderer worker may be stuck")
