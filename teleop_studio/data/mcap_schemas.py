"""Topics, schemas and the encode/decode pair for every recorded stream.

Protobuf messages use the Foxglove schemas so a recording opens in Foxglove and Rerun as is; streams with no
Foxglove equivalent (gamepad state, gate verdicts, gripper state, session bookkeeping) are JSON channels with a
JSON schema. Every message's Foxglove ``timestamp`` equals its MCAP log time (see ``recording`` for the clock).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.Event_pb2 import Event
from foxglove_schemas_protobuf.JointState_pb2 import JointState
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.KeyValuePair_pb2 import KeyValuePair
from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud as PbPointCloud
from foxglove_schemas_protobuf.Pose_pb2 import Pose as PbPose
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from google.protobuf.timestamp_pb2 import Timestamp
from mcap_protobuf.schema import build_file_descriptor_set

from teleop_studio.geometry import wxyz_from_xyzw, xyzw_from_wxyz
from teleop_studio.types import PointCloud, Pose

OPERATOR_FRAME_ID = "operator"  # the ROS-style operator frame of types.OperatorFrame
BASE_FRAME_ID = "base"  # the robot base frame
SIDES = ("left", "right")


def operator_topics(side: str) -> dict[str, str]:
    return {
        "grip": f"/operator/{side}/grip",
        "hand_joints": f"/operator/{side}/hand_joints",
        "buttons": f"/operator/{side}/buttons",
    }


HEAD_TOPIC = "/operator/head"
OPERATOR_META_TOPIC = "/operator/meta"
CLOUD_TOPIC = "/sensors/head/cloud"
EVENTS_TOPIC = "/trial/events"


def command_topic(side: str) -> str:
    return f"/robot/{side}/command"


def joint_states_topic(side: str) -> str:
    return f"/robot/{side}/joint_states"


def ee_topic(side: str) -> str:
    return f"/robot/{side}/ee"


def gripper_topic(side: str) -> str:
    return f"/robot/{side}/gripper"


def gate_topic(side: str) -> str:
    return f"/gate/{side}"


def wrist_topic(side: str) -> str:
    return f"/sensors/{side}_wrist/image"


PROTOBUF_TYPES: dict[str, Any] = {
    "foxglove.PoseInFrame": PoseInFrame,
    "foxglove.PosesInFrame": PosesInFrame,
    "foxglove.JointStates": JointStates,
    "foxglove.PointCloud": PbPointCloud,
    "foxglove.CompressedImage": CompressedImage,
    "foxglove.Event": Event,
}


def protobuf_schema_data(name: str) -> bytes:
    return build_file_descriptor_set(PROTOBUF_TYPES[name]).SerializeToString()


def _obj(props: dict[str, Any]) -> dict[str, Any]:
    return {"type": "object", "properties": props, "required": sorted(props)}


_NUM, _STR, _BOOL, _INT = {"type": "number"}, {"type": "string"}, {"type": "boolean"}, {"type": "integer"}
JSON_SCHEMAS: dict[str, dict[str, Any]] = {
    "teleop.OperatorMeta": _obj({"sequence": _INT, "source": _STR, "t_s": _NUM}),
    "teleop.ControllerButtons": _obj(
        {
            "trigger": _NUM,
            "squeeze": _NUM,
            "buttons": {"type": "array", "items": _BOOL},
            "axes": {"type": "array", "items": _NUM},
        }
    ),
    "teleop.GateDecision": _obj(
        {"side": _STR, "status": _STR, "reason": _STR, "counters": {"type": "object", "additionalProperties": _INT}}
    ),
    "teleop.GripperState": _obj(
        {"sim_time_s": _NUM, "opening_m": _NUM, "closed_cmd": _BOOL, "holding": {"type": ["string", "null"]}}
    ),
}


def json_schema_data(name: str) -> bytes:
    return json.dumps(JSON_SCHEMAS[name]).encode()


# -- encoders (our types -> bytes) -------------------------------------------------------------------------


def timestamp(log_time_ns: int) -> Timestamp:
    return Timestamp(seconds=log_time_ns // 1_000_000_000, nanos=log_time_ns % 1_000_000_000)


def _pb_pose(position_m: np.ndarray, quat_wxyz: np.ndarray) -> PbPose:
    p = np.asarray(position_m, dtype=np.float64)
    q = xyzw_from_wxyz(quat_wxyz)
    assert p.shape == (3,) and q.shape == (4,), (p.shape, q.shape)
    pose = PbPose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in p)
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (float(v) for v in q)
    return pose


def encode_pose(pose: Pose, frame_id: str, log_time_ns: int) -> bytes:
    msg = PoseInFrame(
        timestamp=timestamp(log_time_ns), frame_id=frame_id, pose=_pb_pose(pose.position_m, pose.quat_wxyz)
    )
    return msg.SerializeToString()


def encode_poses(poses_pos_quat_wxyz: np.ndarray, frame_id: str, log_time_ns: int) -> bytes:
    """``poses_pos_quat_wxyz``: (N, 7) position xyz then quaternion wxyz per pose."""
    arr = np.asarray(poses_pos_quat_wxyz, dtype=np.float64)
    assert arr.ndim == 2 and arr.shape[1] == 7, arr.shape
    msg = PosesInFrame(timestamp=timestamp(log_time_ns), frame_id=frame_id, poses=[_pb_pose(r[:3], r[3:]) for r in arr])
    return msg.SerializeToString()


def encode_joint_states(
    names: tuple[str, ...], positions: np.ndarray, velocities: np.ndarray | None, log_time_ns: int
) -> bytes:
    pos = np.asarray(positions, dtype=np.float64)
    assert pos.shape == (len(names),), (pos.shape, names)
    vel = None if velocities is None else np.asarray(velocities, dtype=np.float64)
    assert vel is None or vel.shape == pos.shape, vel.shape if vel is not None else None
    joints = [
        JointState(name=n, position=float(pos[i]), velocity=None if vel is None else float(vel[i]))
        for i, n in enumerate(names)
    ]
    return JointStates(timestamp=timestamp(log_time_ns), joints=joints).SerializeToString()


_CLOUD_DTYPE = np.dtype(
    [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1"), ("alpha", "u1")]
)
_F32, _U8 = PackedElementField.FLOAT32, PackedElementField.UINT8
_CLOUD_OFFSETS = {"x": 0, "y": 4, "z": 8, "red": 12, "green": 13, "blue": 14, "alpha": 15}
assert _CLOUD_DTYPE.itemsize == 16
_CLOUD_FIELDS = [
    PackedElementField(name=n, offset=o, type=_F32 if n in "xyz" else _U8) for n, o in _CLOUD_OFFSETS.items()
]


def encode_cloud(cloud: PointCloud, log_time_ns: int) -> bytes:
    pts = np.asarray(cloud.points_base_m, dtype=np.float32)
    rgb = np.asarray(cloud.colors_rgb, dtype=np.uint8)
    assert pts.ndim == 2 and pts.shape[1] == 3 and rgb.shape == pts.shape, (pts.shape, rgb.shape)
    packed = np.empty(len(pts), dtype=_CLOUD_DTYPE)  # (N,) 16-byte records
    packed["x"], packed["y"], packed["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    packed["red"], packed["green"], packed["blue"] = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    packed["alpha"] = 255
    msg = PbPointCloud(
        timestamp=timestamp(log_time_ns),
        frame_id=BASE_FRAME_ID,
        point_stride=_CLOUD_DTYPE.itemsize,
        fields=_CLOUD_FIELDS,
        data=packed.tobytes(),
    )
    msg.pose.orientation.w = 1.0
    return msg.SerializeToString()


def encode_jpeg(rgb: np.ndarray, frame_id: str, log_time_ns: int, quality: int) -> bytes:
    img = np.asarray(rgb)
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8, (img.shape, img.dtype)
    ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok, "cv2 failed to JPEG-encode a valid uint8 image"
    msg = CompressedImage(timestamp=timestamp(log_time_ns), frame_id=frame_id, format="jpeg", data=jpeg.tobytes())
    return msg.SerializeToString()


def encode_event(name: str, fields: dict[str, str], log_time_ns: int) -> bytes:
    pairs = [KeyValuePair(key="name", value=name)] + [KeyValuePair(key=k, value=v) for k, v in sorted(fields.items())]
    ts = timestamp(log_time_ns)
    return Event(start_time=ts, end_time=ts, metadata=pairs).SerializeToString()


def encode_json(payload: dict[str, Any]) -> bytes:
    return json.dumps(payload, separators=(",", ":")).encode()


# -- decoders (bytes -> numpy / our types) -----------------------------------------------------------------


@dataclass(frozen=True)
class JointSample:
    names: tuple[str, ...]
    positions: np.ndarray  # (J,)
    velocities: np.ndarray  # (J,), NaN where the joint had no velocity


def _pose_from_pb(pose: PbPose) -> Pose:
    p, o = pose.position, pose.orientation
    return Pose(np.array([p.x, p.y, p.z]), wxyz_from_xyzw(np.array([o.x, o.y, o.z, o.w])))


def decode_pose(data: bytes) -> Pose:
    return _pose_from_pb(PoseInFrame.FromString(data).pose)


def decode_poses(data: bytes) -> np.ndarray:
    """-> (N, 7) position xyz then quaternion wxyz."""
    poses = [_pose_from_pb(p) for p in PosesInFrame.FromString(data).poses]
    return np.array([np.concatenate([p.position_m, p.quat_wxyz]) for p in poses]).reshape(-1, 7)


def decode_joint_states(data: bytes) -> JointSample:
    joints = JointStates.FromString(data).joints
    return JointSample(
        names=tuple(j.name for j in joints),
        positions=np.array([j.position for j in joints], dtype=np.float64),
        velocities=np.array([j.velocity if j.HasField("velocity") else np.nan for j in joints], dtype=np.float64),
    )


def decode_cloud(data: bytes, sim_time_s: float) -> PointCloud:
    msg = PbPointCloud.FromString(data)
    assert msg.point_stride == _CLOUD_DTYPE.itemsize, f"unexpected point stride {msg.point_stride}"
    packed = np.frombuffer(msg.data, dtype=_CLOUD_DTYPE)
    pts = np.stack([packed["x"], packed["y"], packed["z"]], axis=1)  # (N, 3)
    rgb = np.stack([packed["red"], packed["green"], packed["blue"]], axis=1)  # (N, 3)
    return PointCloud(points_base_m=pts, colors_rgb=rgb, sim_time_s=sim_time_s)


def decode_jpeg(data: bytes) -> np.ndarray:
    buf = np.frombuffer(CompressedImage.FromString(data).data, dtype=np.uint8)
    bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    assert bgr is not None, "a recorded wrist image is not a decodable JPEG"
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)  # (H, W, 3) uint8


def decode_event(data: bytes) -> tuple[str, dict[str, str]]:
    fields = {kv.key: kv.value for kv in Event.FromString(data).metadata}
    return fields.pop("name", ""), fields


def decode_json(data: bytes) -> dict[str, Any]:
    out = json.loads(data)
    assert isinstance(out, dict), type(out)
    return out
