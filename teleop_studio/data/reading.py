"""``DemoReader``: a recording back into our types, with linear-scan recovery of a truncated file.

A file whose writer was killed has no footer or index, so the indexed reader cannot open it; the reader then
scans records from the start and stops cleanly at the first incomplete one. Every chunk the writer flushed
before dying is recovered (at most ``WriterConfig.flush_every_s`` of data is lost).
"""

from __future__ import annotations

import struct
from collections import defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from teleop_studio.data import mcap_schemas as s
from teleop_studio.data.recording import PARAMS_METADATA, SESSION_METADATA, RecordingError, RecordingMetadata
from teleop_studio.geometry import transform_from_pos_quat_wxyz
from teleop_studio.types import ArmCommand, ArmState, ControllerInput, OperatorFrame, PointCloud, RobotState

Side = Literal["left", "right"]


@dataclass(frozen=True)
class RawMessage:
    topic: str
    schema: str
    log_time_ns: int
    data: bytes

    @property
    def t_s(self) -> float:
        return self.log_time_ns / 1e9


@dataclass(frozen=True)
class RecordingSummary:
    indexed: bool  # False: the file had no usable index (killed writer) and was scanned linearly
    truncated: bool  # the file ends before its footer
    messages_recovered: int
    counts: dict[str, int]
    log_times_ns: dict[str, np.ndarray] = field(repr=False)  # topic -> (n,) int64 in file order


@dataclass(frozen=True)
class TimedCommand:
    t_s: float
    command: ArmCommand


@dataclass(frozen=True)
class TimedState:
    t_s: float
    state: RobotState


@dataclass(frozen=True)
class GateRecord:
    t_s: float
    side: Side
    status: str
    reason: str
    counters: dict[str, int]


@dataclass(frozen=True)
class TimedImage:
    t_s: float
    rgb: np.ndarray  # (H, W, 3) uint8


@dataclass(frozen=True)
class TrialEvent:
    t_s: float
    name: str
    fields: dict[str, str]


_SCAN_ERRORS = (EOFError, McapError, struct.error, ValueError, MemoryError, OSError)


class DemoReader:
    """Reads one recording; every query is a fresh pass over the file (nothing large is held)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            self._file = open(self.path, "rb")  # noqa: SIM115
        except OSError as exc:
            raise RecordingError(f"cannot open recording {self.path}: {exc.strerror or exc}; check the path") from exc
        self._indexed: bool | None = None
        self._truncated = False

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> DemoReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- raw access -------------------------------------------------------------------------------------------
    def _has_index(self) -> bool:
        if self._indexed is None:
            try:
                self._file.seek(0)
                summary = make_reader(self._file).get_summary()
                self._indexed = summary is not None and len(summary.chunk_indexes) > 0
            except _SCAN_ERRORS:
                self._indexed = False
        return self._indexed

    def raw_messages(self, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
        """Undecoded messages: log-time order from the index, or file order from the recovery scan."""
        wanted = None if topics is None else set(topics)
        if self._has_index():
            self._file.seek(0)
            for schema, channel, msg in make_reader(self._file).iter_messages(topics=wanted):
                yield RawMessage(channel.topic, schema.name if schema else "", msg.log_time, msg.data)
            return
        for record in self._scan():
            if isinstance(record, tuple) and (wanted is None or record[0].topic in wanted):
                channel, schema, msg = record
                yield RawMessage(channel.topic, schema.name if schema else "", msg.log_time, msg.data)

    def _scan(self) -> Iterator[tuple[Channel, Schema | None, Message] | Metadata]:
        self._file.seek(0)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        self._truncated = True
        try:
            for record in StreamReader(self._file, record_size_limit=1 << 30).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message) and record.channel_id in channels:
                    ch = channels[record.channel_id]
                    yield ch, schemas.get(ch.schema_id), record
                elif isinstance(record, Metadata):
                    yield record
                elif isinstance(record, Footer):
                    self._truncated = False
        except _SCAN_ERRORS:
            pass  # the first incomplete record: everything before it has been yielded

    def summary(self) -> RecordingSummary:
        times: dict[str, list[int]] = defaultdict(list)
        for m in self.raw_messages():
            times[m.topic].append(m.log_time_ns)
        indexed = self._has_index()
        return RecordingSummary(
            indexed=indexed,
            truncated=False if indexed else self._truncated,
            messages_recovered=sum(len(v) for v in times.values()),
            counts={k: len(v) for k, v in times.items()},
            log_times_ns={k: np.array(v, dtype=np.int64) for k, v in times.items()},
        )

    def metadata(self) -> RecordingMetadata:
        records: dict[str, dict[str, str]] = {}
        if self._has_index():
            self._file.seek(0)
            records = {m.name: dict(m.metadata) for m in make_reader(self._file).iter_metadata()}
        else:
            records = {r.name: dict(r.metadata) for r in self._scan() if isinstance(r, Metadata)}
        if SESSION_METADATA not in records:
            raise RecordingError(f"{self.path} has no {SESSION_METADATA!r} metadata; it was not written by DemoWriter")
        m = records[SESSION_METADATA]
        return RecordingMetadata(
            scene=m["scene"],
            retargeter=m["retargeter"],
            model_version=m["model_version"],
            seed=int(m["seed"]),
            operator_id=m["operator_id"],
            params=records.get(PARAMS_METADATA, {}),
        )

    # -- typed streams ----------------------------------------------------------------------------------------
    def _by_time(self, topics: Iterable[str]) -> dict[int, dict[str, bytes]]:
        grouped: dict[int, dict[str, bytes]] = defaultdict(dict)
        for m in self.raw_messages(topics):
            grouped[m.log_time_ns][m.topic] = m.data
        return dict(sorted(grouped.items()))

    def operator_frames(self) -> list[OperatorFrame]:
        topics = [s.OPERATOR_META_TOPIC, s.HEAD_TOPIC] + [
            t for side in s.SIDES for t in s.operator_topics(side).values()
        ]
        frames = []
        for parts in self._by_time(topics).values():
            if s.OPERATOR_META_TOPIC not in parts or s.HEAD_TOPIC not in parts:
                continue  # a frame cut in half by the truncation
            meta = s.decode_json(parts[s.OPERATOR_META_TOPIC])
            hands = {side: _controller(parts, s.operator_topics(side)) for side in s.SIDES}
            frames.append(
                OperatorFrame(
                    t_s=meta["t_s"],
                    sequence=meta["sequence"],
                    source=meta["source"],
                    head=s.decode_pose(parts[s.HEAD_TOPIC]),
                    **hands,
                )
            )
        return frames

    def commands(self, side: Side) -> list[TimedCommand]:
        out = []
        for m in self.raw_messages([s.command_topic(side)]):
            joints = s.decode_joint_states(m.data)
            assert joints.names[-1] == f"{side}_gripper_closed", joints.names
            cmd = ArmCommand(side=side, q_target_rad=joints.positions[:-1], gripper_closed=joints.positions[-1] > 0.5)
            out.append(TimedCommand(m.t_s, cmd))
        return out

    def robot_states(self) -> list[TimedState]:
        topics = [t for side in s.SIDES for t in (s.joint_states_topic(side), s.ee_topic(side), s.gripper_topic(side))]
        out = []
        for ns, parts in self._by_time(topics).items():
            if len(parts) != len(topics):
                continue
            arms = {side: _arm_state(parts, side) for side in s.SIDES}
            sim_time_s = s.decode_json(parts[s.gripper_topic("left")])["sim_time_s"]
            out.append(TimedState(ns / 1e9, RobotState(sim_time_s=sim_time_s, arms=arms)))  # type: ignore[arg-type]
        return out

    def gate_records(self, side: Side) -> list[GateRecord]:
        out = []
        for m in self.raw_messages([s.gate_topic(side)]):
            p = s.decode_json(m.data)
            out.append(GateRecord(m.t_s, side, p["status"], p["reason"], {k: int(v) for k, v in p["counters"].items()}))
        return out

    def clouds(self) -> Iterator[tuple[float, PointCloud]]:
        for m in self.raw_messages([s.CLOUD_TOPIC]):
            yield m.t_s, s.decode_cloud(m.data, sim_time_s=m.t_s)

    def wrist_images(self, side: Side) -> Iterator[TimedImage]:
        for m in self.raw_messages([s.wrist_topic(side)]):
            yield TimedImage(m.t_s, s.decode_jpeg(m.data))

    def events(self) -> list[TrialEvent]:
        out = []
        for m in self.raw_messages([s.EVENTS_TOPIC]):
            name, fields = s.decode_event(m.data)
            out.append(TrialEvent(m.t_s, name, fields))
        return out


def _controller(parts: dict[str, bytes], topics: dict[str, str]) -> ControllerInput | None:
    if topics["grip"] not in parts or topics["buttons"] not in parts:
        return None
    b: dict[str, Any] = s.decode_json(parts[topics["buttons"]])
    hand = parts.get(topics["hand_joints"])
    return ControllerInput(
        grip=s.decode_pose(parts[topics["grip"]]),
        trigger=b["trigger"],
        squeeze=b["squeeze"],
        buttons=tuple(b["buttons"]),
        axes=tuple(b["axes"]),
        hand_joints=None if hand is None else s.decode_poses(hand),
    )


def _arm_state(parts: dict[str, bytes], side: str) -> ArmState:
    joints = s.decode_joint_states(parts[s.joint_states_topic(side)])
    ee = s.decode_pose(parts[s.ee_topic(side)])
    g = s.decode_json(parts[s.gripper_topic(side)])
    return ArmState(
        q_rad=joints.positions,
        dq_rad_s=joints.velocities,
        T_base_ee=transform_from_pos_quat_wxyz(ee.position_m, ee.quat_wxyz),
        gripper_opening_m=g["opening_m"],
        gripper_closed_cmd=g["closed_cmd"],
        holding=g["holding"],
    )
