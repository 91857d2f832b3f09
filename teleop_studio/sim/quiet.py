"""Silence pybullet's C-level chatter (build banner, per-link inertia warnings) on the user's terminal.

pybullet prints with C ``printf`` straight to file descriptors 1 and 2, which Python's redirect helpers
cannot catch, so we swap the descriptors themselves for the duration of the call.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def quiet_c_output() -> Iterator[None]:
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)
