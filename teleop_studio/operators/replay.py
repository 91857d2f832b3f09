"""Replay of recorded headset + controller sessions (the ``vr_tracking`` CSV format) as an operator source.

Format (the ``cschell/kinematic-maze`` conversion): ``delta_time_ms`` (despite the name, milliseconds since
the first row), ``head_pos_{x,y,z}``, ``left_hand_pos_*``, ``right_hand_pos_*`` in centimetres in Unity's
left-handed y-up frame, and ``*_rot_*`` unit quaternions whose component order differs between files, so it
is read from the header, never assumed. Other columns (an index, ``drawing``) are ignored. A hand whose cells
are all empty in a row is untracked there (the arm holds); a partly empty hand is an error.

The recordings have no buttons, so the caller picks a constant ``squeeze`` (1.0: deadman held throughout)
and ``trigger`` (0.0: gripper open). Playback follows the recorded timing against an injected clock, so tests
can play a 7 s session in a fraction of that; ``loop=True`` restarts at the end (the wrap is a jump the
safety gate rejects, after which the clutch re-anchors).
"""

from __future__ import annotations

import csv
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teleop_studio.errors import TeleopError
from teleop_studio.operators.frames import operator_from_unity
from teleop_studio.operators.source import OperatorSource
from teleop_studio.types import ControllerInput, OperatorFrame, Pose

_TRACKED = ("head", "left_hand", "right_hand")
_QUAT_TOLERANCE = 0.05  # files store 3-6 decimals; beyond this a "quaternion" is not one


class ReplayError(TeleopError):
    """A recording cannot be found or read."""


class ReplayFormatError(ReplayError, ValueError):
    """A recording's header or rows do not match the vr_tracking CSV format."""


@dataclass(frozen=True)
class TrackedSeries:
    """One device over time, in the operator frame."""

    position_m: np.ndarray  # (T, 3)
    quat_wxyz: np.ndarray  # (T, 4)
    tracked: np.ndarray  # (T,) bool; False rows hold zeros/identity


@dataclass(frozen=True)
class Recording:
    path: Path
    t_s: np.ndarray  # (T,) seconds since the first row
    head: TrackedSeries
    hands: dict[str, TrackedSeries]  # "left"/"right" -> series; a side missing from the file is absent

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])


def _columns(header: list[str], prefix: str) -> list[int] | None:
    """Column indices of ``prefix``'s position (x, y, z) then quaternion (w, x, y, z), or None if absent."""
    names = [f"{prefix}_pos_{a}" for a in "xyz"] + [f"{prefix}_rot_{a}" for a in "wxyz"]
    present = [n in header for n in names]
    if not any(present):
        return None
    if not all(present):
        missing = [n for n, p in zip(names, present, strict=True) if not p]
        raise ReplayFormatError(f"columns {missing} are missing while other {prefix} columns exist; fix the header")
    return [header.index(n) for n in names]


def _number(path: Path, line: int, column: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ReplayFormatError(f"{path.name} line {line}: column {column!r} = {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ReplayFormatError(f"{path.name} line {line}: column {column!r} = {text!r} is not finite")
    return value


def load_vr_tracking_csv(path: str | Path) -> Recording:
    """Read and convert a recording (cm -> m, Unity -> operator frame); raise ``ReplayFormatError`` naming
    the file, line and column of the first problem."""
    path = Path(path)
    if not path.is_file():
        raise ReplayError(f"recording {path} does not exist; pass the path of a vr_tracking CSV file")
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ReplayFormatError(f"{path.name} is empty; expected a header and at least one row")
    header = [h.strip() for h in rows[0]]
    if "delta_time_ms" not in header:
        raise ReplayFormatError(f"{path.name} has no 'delta_time_ms' column; its columns are {header}")
    groups = {name: _columns(header, name) for name in _TRACKED}
    if groups["head"] is None:
        raise ReplayFormatError(f"{path.name} has no head_pos_*/head_rot_* columns; the retargeter needs the head")
    if groups["left_hand"] is None and groups["right_hand"] is None:
        raise ReplayFormatError(f"{path.name} has neither left_hand_* nor right_hand_* columns")
    body = [r for r in rows[1:] if any(cell.strip() for cell in r)]
    if not body:
        raise ReplayFormatError(f"{path.name} has a header but no rows")
    t_col = header.index("delta_time_ms")
    n = len(body)
    t_ms = np.empty(n)
    raw = {name: np.zeros((n, 7)) for name, cols in groups.items() if cols is not None}
    tracked = {name: np.ones(n, dtype=bool) for name in raw}
    for i, row in enumerate(body):
        line = i + 2
        if len(row) < len(header):
            raise ReplayFormatError(f"{path.name} line {line} has {len(row)} cells, the header has {len(header)}")
        t_ms[i] = _number(path, line, "delta_time_ms", row[t_col])
        for name, cols in groups.items():
            if cols is None:
                continue
            cells = [row[c].strip() for c in cols]
            if name != "head" and not any(cells):
                tracked[name][i] = False
                raw[name][i, 3] = 1.0
                continue
            raw[name][i] = [_number(path, line, header[c], cell) for c, cell in zip(cols, cells, strict=True)]
            norm = float(np.linalg.norm(raw[name][i, 3:]))
            if abs(norm - 1.0) > _QUAT_TOLERANCE:
                raise ReplayFormatError(f"{path.name} line {line}: {name} quaternion has norm {norm:.3f}, not 1")
    if (np.diff(t_ms) < 0).any():
        bad = int(np.argmax(np.diff(t_ms) < 0)) + 3
        raise ReplayFormatError(f"{path.name} line {bad}: delta_time_ms goes backwards (it is time since the start)")
    series = {name: _series(values, tracked[name]) for name, values in raw.items()}
    hands = {name.removesuffix("_hand"): s for name, s in series.items() if name != "head"}
    return Recording(path=path, t_s=(t_ms - t_ms[0]) / 1e3, head=series["head"], hands=hands)


def _series(values: np.ndarray, tracked: np.ndarray) -> TrackedSeries:
    assert values.ndim == 2 and values.shape[1] == 7, values.shape
    quat = values[:, 3:] / np.linalg.norm(values[:, 3:], axis=1, keepdims=True)  # (T, 4) stored rounded
    position_m, quat_wxyz = operator_from_unity(values[:, :3] / 100.0, quat)  # cm -> m
    return TrackedSeries(position_m=position_m, quat_wxyz=quat_wxyz, tracked=tracked.copy())


class ReplaySource(OperatorSource):
    """Plays a :class:`Recording` at its recorded timing; the clock starts at the first ``latest()``."""

    name = "replay"

    def __init__(
        self,
        recording: Recording,
        *,
        clock: Callable[[], float] = time.monotonic,
        loop: bool = False,
        squeeze: float = 1.0,
        trigger: float = 0.0,
        speed: float = 1.0,
    ):
        if not (0.0 <= squeeze <= 1.0 and 0.0 <= trigger <= 1.0):
            raise ReplayError(f"squeeze and trigger must be within 0..1, got {squeeze!r} and {trigger!r}")
        if not (math.isfinite(speed) and speed > 0):
            raise ReplayError(f"speed must be a positive playback factor (1.0 = recorded timing), got {speed!r}")
        self.recording, self.clock, self.loop = recording, clock, loop
        self.squeeze, self.trigger, self.speed = squeeze, trigger, speed
        # One sample period past the end before wrapping, so the last sample is shown for as long as the others.
        period = float(np.median(np.diff(recording.t_s))) if len(recording.t_s) > 1 else 0.01
        self._cycle_s = recording.duration_s + period
        self._lock = threading.Lock()
        self._t0: float | None = None
        self._cached: tuple[int, int, OperatorFrame] | None = None  # (cycle, index, frame)

    def restart(self) -> None:
        with self._lock:
            self._t0, self._cached = None, None

    @property
    def finished(self) -> bool:
        """True once a non-looping replay has shown its last sample."""
        return not self.loop and self._position()[1] == len(self.recording.t_s) - 1

    def latest(self) -> OperatorFrame | None:
        cycle, index = self._position()
        with self._lock:
            if self._cached is not None and self._cached[:2] == (cycle, index):
                return self._cached[2]
            assert self._t0 is not None
            t_s = self._t0 + (cycle * self._cycle_s + float(self.recording.t_s[index])) / self.speed
            frame = self._frame(index, t_s, cycle * len(self.recording.t_s) + index)
            self._cached = (cycle, index, frame)
            return frame

    def wait_new(self, timeout_s: float) -> bool:
        cycle, index = self._position()
        t_rec = self.recording.t_s
        if index + 1 < len(t_rec):
            assert self._t0 is not None
            due = self._t0 + (cycle * self._cycle_s + float(t_rec[index + 1])) / self.speed
            wait = min(timeout_s, due - self.clock())
        else:
            wait = timeout_s
        threading.Event().wait(max(0.0, wait))
        return self._position() != (cycle, index)

    def _position(self) -> tuple[int, int]:
        with self._lock:
            now = self.clock()
            if self._t0 is None:
                self._t0 = now
            elapsed = (now - self._t0) * self.speed
        t_rec = self.recording.t_s
        if self.loop:
            cycle, elapsed = divmod(elapsed, self._cycle_s)
        else:
            cycle = 0
        index = int(np.searchsorted(t_rec, elapsed, side="right")) - 1
        return int(cycle), min(max(index, 0), len(t_rec) - 1)

    def _frame(self, index: int, t_s: float, sequence: int) -> OperatorFrame:
        rec = self.recording
        head = Pose(rec.head.position_m[index].copy(), rec.head.quat_wxyz[index].copy())
        hands: dict[str, ControllerInput | None] = {}
        for side in ("left", "right"):
            s = rec.hands.get(side)
            if s is None or not s.tracked[index]:
                hands[side] = None
                continue
            grip = Pose(s.position_m[index].copy(), s.quat_wxyz[index].copy())
            hands[side] = ControllerInput(grip=grip, trigger=self.trigger, squeeze=self.squeeze)
        return OperatorFrame(t_s=t_s, sequence=sequence, source="replay", head=head, **hands)
