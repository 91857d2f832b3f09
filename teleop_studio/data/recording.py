"""``DemoWriter``: one MCAP file per session, Foxglove protobuf schemas, crash-bounded loss.

Clock: every message's log time (and its Foxglove ``timestamp``) is the sample's ``t_s`` in integer
nanoseconds, on the session clock the caller stamps with. The live studio uses ``time.monotonic()`` (the clock
of ``OperatorFrame.t_s``); ``RobotState.sim_time_s`` is kept inside the gripper message. Publish time = log time.

Crash safety: the chunk in progress is closed and handed to the OS at least every ``flush_every_s`` of wall
time (no fsync: a killed process loses nothing the OS already holds), so ``kill -9`` loses at most that much;
``DemoReader`` recovers the rest by a linear scan.
"""

from __future__ import annotations

import dataclasses
import errno
import io
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Literal

import numpy as np
from mcap.writer import CompressionType, Writer

from teleop_studio.control.safety_gate import GateDecision
from teleop_studio.data import mcap_schemas as s
from teleop_studio.errors import TeleopError
from teleop_studio.geometry import quat_wxyz_from_matrix
from teleop_studio.types import ArmCommand, ControllerInput, OperatorFrame, PointCloud, Pose, RobotState

Side = Literal["left", "right"]
SESSION_METADATA = "teleop_studio.session"
PARAMS_METADATA = "teleop_studio.params"
CLOCK_NOTE = "log_time = sample t_s (session clock, time.monotonic in the live studio) in ns"


class RecordingError(TeleopError, OSError):
    """A recording cannot be opened, written or read; the message says why and what to do."""


@dataclass(frozen=True)
class RecordingMetadata:
    scene: str
    retargeter: str
    model_version: str = ""
    seed: int = 0
    operator_id: str = ""
    params: Mapping[str, str] = field(default_factory=dict)  # free-form, strings only (MCAP metadata is str->str)


@dataclass(frozen=True)
class WriterConfig:
    flush_every_s: float | None = 0.5  # wall time between chunk flushes: the most a kill -9 loses; None: by size
    # only (offline writers such as the synthetic data: the same messages then give the same bytes)
    chunk_size_bytes: int = 512 * 1024
    jpeg_quality: int = 85
    compression: Literal["zstd", "lz4", "none"] = "zstd"

    def __post_init__(self) -> None:
        if self.flush_every_s is not None and not 0.0 < self.flush_every_s <= 1.0:
            raise RecordingError(f"WriterConfig.flush_every_s must be in (0, 1] s, got {self.flush_every_s!r}")
        if self.chunk_size_bytes < 1024:
            raise RecordingError(f"WriterConfig.chunk_size_bytes must be >= 1024, got {self.chunk_size_bytes!r}")
        if not 1 <= self.jpeg_quality <= 100:
            raise RecordingError(f"WriterConfig.jpeg_quality must be in 1..100, got {self.jpeg_quality!r}")


_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


def _disk_hint(exc: OSError) -> str:
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return "the disk is full: free space or record to another volume"
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return "the location is not writable: choose a directory you can write to"
    if exc.errno == errno.ENOENT:
        return "the directory does not exist: create it first or choose another path"
    return "check the path and the disk"


class DemoWriter:
    """Writes one session. Not thread-safe: use ``Recorder`` to write from a live loop."""

    def __init__(
        self,
        path: str | Path,
        metadata: RecordingMetadata,
        joint_names: Mapping[Side, tuple[str, ...]],
        config: WriterConfig | None = None,
        *,
        stream: IO[bytes] | None = None,
    ):
        """Open ``path`` (or write to ``stream``, e.g. a test double) and write the header and metadata."""
        self.path = Path(path)
        self.config = config or WriterConfig()
        for side in s.SIDES:
            if len(joint_names.get(side, ())) != 7:  # type: ignore[call-overload]
                raise RecordingError(f"joint_names[{side!r}] must list the arm's 7 joints, got {joint_names!r}")
        self._joint_names = dict(joint_names)
        self._failed: RecordingError | None = None
        self._closed = False
        self.messages_written = 0
        try:
            self._file: IO[bytes] = stream if stream is not None else open(self.path, "wb")  # noqa: SIM115
        except OSError as exc:
            raise RecordingError(
                f"cannot open recording {self.path}: {exc.strerror or exc}; {_disk_hint(exc)}"
            ) from exc
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._last_flush = time.monotonic()
        self._guard(self._start, metadata)

    def _start(self, metadata: RecordingMetadata) -> None:
        self._mcap = Writer(
            self._file, chunk_size=self.config.chunk_size_bytes, compression=_COMPRESSION[self.config.compression]
        )
        self._mcap.start(profile="", library="teleop_studio")
        session = {k: str(v) for k, v in dataclasses.asdict(metadata).items() if k != "params"}
        session["clock"] = CLOCK_NOTE
        for side, names in self._joint_names.items():
            session[f"joint_names_{side}"] = ",".join(names)
        self._mcap.add_metadata(SESSION_METADATA, session)
        self._mcap.add_metadata(PARAMS_METADATA, {str(k): str(v) for k, v in metadata.params.items()})
        self._mcap.flush()

    # -- plumbing ---------------------------------------------------------------------------------------------
    def _guard(self, fn, *args):  # type: ignore[no-untyped-def]
        if self._failed is not None:
            raise RecordingError(f"recording {self.path} already failed ({self._failed}); start a new one")
        if self._closed:
            raise RecordingError(f"recording {self.path} is closed; open a new DemoWriter to record more")
        try:
            return fn(*args)
        except OSError as exc:
            self._failed = RecordingError(f"writing {self.path} failed: {exc.strerror or exc}; {_disk_hint(exc)}")
            raise self._failed from exc

    def _channel(self, topic: str, schema: str) -> int:
        if topic not in self._channels:
            if schema not in self._schemas:
                if schema in s.PROTOBUF_TYPES:
                    self._schemas[schema] = self._mcap.register_schema(
                        schema, "protobuf", s.protobuf_schema_data(schema)
                    )
                else:
                    self._schemas[schema] = self._mcap.register_schema(schema, "jsonschema", s.json_schema_data(schema))
            encoding = "protobuf" if schema in s.PROTOBUF_TYPES else "json"
            self._channels[topic] = self._mcap.register_channel(topic, encoding, self._schemas[schema])
        return self._channels[topic]

    def _add(self, topic: str, schema: str, log_time_ns: int, data: bytes) -> None:
        def add() -> None:
            ch = self._channel(topic, schema)
            self._mcap.add_message(ch, log_time=log_time_ns, data=data, publish_time=log_time_ns)
            self.messages_written += 1
            self._maybe_flush()

        self._guard(add)

    def _maybe_flush(self) -> None:
        if self.config.flush_every_s is None:
            return
        now = time.monotonic()
        if now - self._last_flush >= self.config.flush_every_s:
            self._mcap.flush()
            self._last_flush = now

    def maybe_flush(self) -> None:
        """Flush if ``flush_every_s`` has passed; call it when idle so a quiet stream still reaches the disk."""
        self._guard(self._maybe_flush)

    # -- typed streams ----------------------------------------------------------------------------------------
    def write_operator_frame(self, frame: OperatorFrame) -> None:
        ns = _ns(frame.t_s)
        meta = {"sequence": int(frame.sequence), "source": str(frame.source), "t_s": float(frame.t_s)}
        self._add(s.OPERATOR_META_TOPIC, "teleop.OperatorMeta", ns, s.encode_json(meta))
        self._add(s.HEAD_TOPIC, "foxglove.PoseInFrame", ns, s.encode_pose(frame.head, s.OPERATOR_FRAME_ID, ns))
        for side in s.SIDES:
            ctrl: ControllerInput | None = getattr(frame, side)
            if ctrl is not None:
                self._write_controller(side, ctrl, ns)

    def _write_controller(self, side: str, ctrl: ControllerInput, ns: int) -> None:
        topics = s.operator_topics(side)
        self._add(topics["grip"], "foxglove.PoseInFrame", ns, s.encode_pose(ctrl.grip, s.OPERATOR_FRAME_ID, ns))
        buttons = {
            "trigger": float(ctrl.trigger),
            "squeeze": float(ctrl.squeeze),
            "buttons": [bool(b) for b in ctrl.buttons],
            "axes": [float(a) for a in ctrl.axes],
        }
        self._add(topics["buttons"], "teleop.ControllerButtons", ns, s.encode_json(buttons))
        if ctrl.hand_joints is not None:
            joints = np.asarray(ctrl.hand_joints)
            assert joints.shape == (25, 7), joints.shape
            self._add(
                topics["hand_joints"], "foxglove.PosesInFrame", ns, s.encode_poses(joints, s.OPERATOR_FRAME_ID, ns)
            )

    def write_command(self, cmd: ArmCommand, t_s: float) -> None:
        """Joint targets plus a ``<side>_gripper_closed`` pseudo-joint (position 1.0 = close, 0.0 = open)."""
        ns = _ns(t_s)
        names = (*self._joint_names[cmd.side], f"{cmd.side}_gripper_closed")
        q = np.append(np.asarray(cmd.q_target_rad, dtype=np.float64), 1.0 if cmd.gripper_closed else 0.0)
        self._add(s.command_topic(cmd.side), "foxglove.JointStates", ns, s.encode_joint_states(names, q, None, ns))

    def write_robot_state(self, state: RobotState, t_s: float) -> None:
        ns = _ns(t_s)
        for side, arm in state.arms.items():
            data = s.encode_joint_states(self._joint_names[side], arm.q_rad, arm.dq_rad_s, ns)
            self._add(s.joint_states_topic(side), "foxglove.JointStates", ns, data)
            T = np.asarray(arm.T_base_ee)
            assert T.shape == (4, 4), T.shape
            ee = Pose(T[:3, 3].copy(), quat_wxyz_from_matrix(T[:3, :3]))
            self._add(s.ee_topic(side), "foxglove.PoseInFrame", ns, s.encode_pose(ee, s.BASE_FRAME_ID, ns))
            gripper = {
                "sim_time_s": float(state.sim_time_s),
                "opening_m": float(arm.gripper_opening_m),
                "closed_cmd": bool(arm.gripper_closed_cmd),
                "holding": arm.holding,
            }
            self._add(s.gripper_topic(side), "teleop.GripperState", ns, s.encode_json(gripper))

    def write_gate(self, decision: GateDecision, t_s: float) -> None:
        """The verdict only; the decision's command goes through :meth:`write_command`."""
        payload = {
            "side": decision.side,
            "status": decision.status,
            "reason": decision.reason,
            "counters": dataclasses.asdict(decision.counters),
        }
        self._add(s.gate_topic(decision.side), "teleop.GateDecision", _ns(t_s), s.encode_json(payload))

    def write_cloud(self, cloud: PointCloud, t_s: float) -> None:
        ns = _ns(t_s)
        self._add(s.CLOUD_TOPIC, "foxglove.PointCloud", ns, s.encode_cloud(cloud, ns))

    def write_wrist_image(self, side: Side, rgb: np.ndarray, t_s: float) -> None:
        """``rgb``: (H, W, 3) uint8, JPEG-encoded here."""
        ns = _ns(t_s)
        data = s.encode_jpeg(rgb, f"{side}_wrist_camera", ns, self.config.jpeg_quality)
        self._add(s.wrist_topic(side), "foxglove.CompressedImage", ns, data)

    def write_event(self, name: str, t_s: float, **fields: object) -> None:
        ns = _ns(t_s)
        self._add(
            s.EVENTS_TOPIC, "foxglove.Event", ns, s.encode_event(name, {k: str(v) for k, v in fields.items()}, ns)
        )

    # -- lifecycle --------------------------------------------------------------------------------------------
    @property
    def failed(self) -> RecordingError | None:
        return self._failed

    def close(self) -> None:
        """Write the index and close the file. After a failure the file is closed and the error (already raised
        once) is not raised again; whatever reached the disk is recoverable with ``DemoReader``."""
        if self._closed:
            return
        try:
            if self._failed is None:
                self._guard(self._mcap.finish)
        finally:
            self._closed = True
            try:
                self._file.close()
            except OSError as exc:
                if self._failed is None:
                    self._failed = RecordingError(f"closing {self.path} failed: {exc}; {_disk_hint(exc)}")
                    raise self._failed from exc

    def __enter__(self) -> DemoWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def fake_full_disk(limit_bytes: int) -> IO[bytes]:
    """A stream that raises ENOSPC once ``limit_bytes`` have been written (for tests and drills)."""
    return _FullDisk(limit_bytes)


class _FullDisk(io.BytesIO):
    def __init__(self, limit_bytes: int):
        super().__init__()
        self._limit = limit_bytes

    def write(self, data) -> int:  # type: ignore[no-untyped-def, override]
        if self.tell() + len(data) > self._limit:
            raise OSError(errno.ENOSPC, "No space left on device")
        return super().write(data)
