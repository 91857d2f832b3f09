"""Strict parsing of the headset page's JSON messages, and their conversion to ``OperatorFrame``.

The schema is documented in ``webxr_gateway``'s module docstring. Everything here is pure (no I/O, no
clock), so it is tested without a socket. Validation is deliberately strict: the safety gate downstream
checks again, but a frame that is malformed here is dropped before anything can read it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from teleop_studio.errors import TeleopError
from teleop_studio.geometry import wxyz_from_xyzw
from teleop_studio.operators.frames import operator_from_webxr
from teleop_studio.types import HAND_JOINT_COUNT, ControllerInput, OperatorFrame, Pose

MAX_MESSAGE_BYTES = 64 * 1024  # a frame with two tracked hands is ~10 KiB
MAX_POSITION_M = 100.0  # tracking spaces are room-sized; anything beyond is a bug or an attack
MAX_BUTTONS = 32
MAX_AXES = 16
QUAT_NORM_TOLERANCE = 1e-2  # WebXR quaternions are unit up to float32 rounding

Role = Literal["control", "viewer"]
Visibility = Literal["visible", "visible-blurred", "hidden"]
ErrorCode = Literal[
    "too_large", "binary", "bad_json", "bad_schema", "unknown_type", "not_authenticated", "not_controller"
]


class MessageError(TeleopError, ValueError):
    """A message from the headset page is malformed; it was dropped. ``code`` names the failure class."""

    def __init__(self, code: ErrorCode, message: str) -> None:
        super().__init__(message)
        self.code: ErrorCode = code


@dataclass(frozen=True)
class Hello:
    token: str | None
    role: Role


@dataclass(frozen=True)
class Pause:
    reason: str


@dataclass(frozen=True)
class TakeControl:
    pass


@dataclass(frozen=True)
class ReleaseControl:
    pass


@dataclass(frozen=True)
class WebXRHand:
    """One input source as the page sent it, still in WebXR's frame (y up, -z forward), quaternions xyzw."""

    grip_xyz_m: np.ndarray | None  # (3,)
    grip_quat_xyzw: np.ndarray | None  # (4,)
    button_values: tuple[float, ...]
    buttons_pressed: tuple[bool, ...]
    axes: tuple[float, ...]
    hand_xyz_quat_xyzw: np.ndarray | None  # (25, 7)


@dataclass(frozen=True)
class FrameMessage:
    seq: int
    t_page_ms: float
    head_xyz_m: np.ndarray  # (3,)
    head_quat_xyzw: np.ndarray  # (4,)
    left: WebXRHand | None
    right: WebXRHand | None
    visibility: Visibility


ClientMessage = Hello | FrameMessage | Pause | TakeControl | ReleaseControl


def _reject_constant(token: str) -> float:
    raise MessageError("bad_json", f"non-finite number {token!r} in JSON; send finite numbers only")


def decode_message(raw: str | bytes) -> dict:
    """Size, kind and JSON checks of one raw WebSocket message (cheap: done for every message received)."""
    if isinstance(raw, bytes | bytearray | memoryview):
        raise MessageError("binary", "binary messages are not accepted; send JSON text messages")
    if len(raw) > MAX_MESSAGE_BYTES:  # characters, not bytes; the socket's own limit caps bytes
        raise MessageError("too_large", f"message of {len(raw)} characters exceeds {MAX_MESSAGE_BYTES}")
    try:
        data = json.loads(raw, parse_constant=_reject_constant)
    except MessageError:
        raise
    except (ValueError, RecursionError) as exc:
        raise MessageError("bad_json", f"message is not valid JSON ({exc.__class__.__name__})") from None
    if not isinstance(data, dict):
        raise MessageError("bad_schema", "message must be a JSON object with a 'type' field")
    return data


def parse_client_message(data: dict) -> ClientMessage:
    """Validate a decoded message against the schema; raise ``MessageError`` saying what is wrong."""
    kind = data.get("type")
    if kind == "frame":
        return _parse_frame(data)
    if kind == "hello":
        return _parse_hello(data)
    if kind == "pause":
        reason = data.get("reason", "")
        return Pause(reason=reason[:200] if isinstance(reason, str) else "")
    if kind == "take_control":
        return TakeControl()
    if kind == "release_control":
        return ReleaseControl()
    raise MessageError(
        "unknown_type", f"unknown message type {kind!r}; valid: frame, hello, pause, take_control, release_control"
    )


def _parse_hello(data: dict) -> Hello:
    token = data.get("token")
    role = data.get("role", "control")
    if token is not None and not isinstance(token, str):
        raise MessageError("bad_schema", "hello.token must be a string")
    if role not in ("control", "viewer"):
        raise MessageError("bad_schema", f"hello.role must be 'control' or 'viewer', got {role!r}")
    return Hello(token=token, role=role)


def _parse_frame(data: dict) -> FrameMessage:
    seq = data.get("seq")
    if not isinstance(seq, int) or isinstance(seq, bool) or not 0 <= seq < 2**53:
        raise MessageError("bad_schema", "frame.seq must be a non-negative integer")
    visibility = data.get("visibility", "visible")
    if visibility not in ("visible", "visible-blurred", "hidden"):
        raise MessageError("bad_schema", "frame.visibility must be 'visible', 'visible-blurred' or 'hidden'")
    head = _require(data, "head", dict, "frame")
    head_xyz, head_quat = _parse_pose(head, "frame.head")
    return FrameMessage(
        seq=seq,
        t_page_ms=_finite(data.get("t_ms"), "frame.t_ms", bound=1e13),
        head_xyz_m=head_xyz,
        head_quat_xyzw=head_quat,
        left=_parse_hand(data.get("left"), "frame.left"),
        right=_parse_hand(data.get("right"), "frame.right"),
        visibility=visibility,
    )


def _parse_hand(data: object, where: str) -> WebXRHand | None:
    if data is None:
        return None
    if not isinstance(data, dict):
        raise MessageError("bad_schema", f"{where} must be an object or null")
    grip = data.get("grip")
    grip_xyz = grip_quat = None
    if grip is not None:
        if not isinstance(grip, dict):
            raise MessageError("bad_schema", f"{where}.grip must be an object {{p, q}} or null")
        grip_xyz, grip_quat = _parse_pose(grip, f"{where}.grip")
    buttons = data.get("buttons", [])
    if not isinstance(buttons, list) or len(buttons) > MAX_BUTTONS:
        raise MessageError("bad_schema", f"{where}.buttons must be a list of at most {MAX_BUTTONS} buttons")
    values, pressed = [], []
    for i, button in enumerate(buttons):
        if not isinstance(button, dict) or not isinstance(button.get("pressed"), bool):
            raise MessageError("bad_schema", f"{where}.buttons[{i}] must be {{pressed: bool, value: number}}")
        values.append(_finite(button.get("value"), f"{where}.buttons[{i}].value", bound=1.0, low=0.0))
        pressed.append(button["pressed"])
    axes = data.get("axes", [])
    if not isinstance(axes, list) or len(axes) > MAX_AXES:
        raise MessageError("bad_schema", f"{where}.axes must be a list of at most {MAX_AXES} numbers")
    axis_values = tuple(_finite(a, f"{where}.axes[{i}]", bound=1.0) for i, a in enumerate(axes))
    hand = data.get("hand")
    hand_array = None if hand is None else _parse_hand_joints(hand, f"{where}.hand")
    if grip is None and hand_array is None:
        return None  # not tracked this frame
    return WebXRHand(grip_xyz, grip_quat, tuple(values), tuple(pressed), axis_values, hand_array)


def _parse_hand_joints(hand: object, where: str) -> np.ndarray:
    if not isinstance(hand, list) or len(hand) != HAND_JOINT_COUNT:
        raise MessageError("bad_schema", f"{where} must be a list of {HAND_JOINT_COUNT} joints or null")
    rows = []
    for i, joint in enumerate(hand):
        if not isinstance(joint, list) or len(joint) != 7:
            raise MessageError("bad_schema", f"{where}[{i}] must be [x, y, z, qx, qy, qz, qw]")
        rows.append(_vector(joint[:3], f"{where}[{i}]", MAX_POSITION_M) + _unit_quat(joint[3:], f"{where}[{i}]"))
    return np.asarray(rows, dtype=np.float64)  # (25, 7)


def _parse_pose(pose: dict, where: str) -> tuple[np.ndarray, np.ndarray]:
    p = _require(pose, "p", list, where)
    q = _require(pose, "q", list, where)
    if len(p) != 3 or len(q) != 4:
        raise MessageError("bad_schema", f"{where} needs p: [x, y, z] and q: [x, y, z, w]")
    return np.asarray(_vector(p, f"{where}.p", MAX_POSITION_M)), np.asarray(_unit_quat(q, f"{where}.q"))


def _unit_quat(q: list, where: str) -> list[float]:
    values = _vector(q, where, 1.0 + QUAT_NORM_TOLERANCE)
    norm = math.sqrt(sum(v * v for v in values))
    if abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
        raise MessageError("bad_schema", f"{where} quaternion has norm {norm:.4f}; send a unit quaternion")
    return [v / norm for v in values]


def _vector(values: list, where: str, bound: float) -> list[float]:
    return [_finite(v, where, bound=bound) for v in values]


def _finite(value: object, where: str, *, bound: float, low: float | None = None) -> float:
    if not (_is_int(value) or isinstance(value, float)):
        raise MessageError("bad_schema", f"{where} must be a number")
    if isinstance(value, int) and abs(value) > bound:  # avoid float() overflow on 10**400
        raise MessageError("bad_schema", f"{where} is out of range [-{bound}, {bound}]")
    number = float(value)  # type: ignore[arg-type]
    low = -bound if low is None else low
    if not math.isfinite(number) or not low <= number <= bound:
        raise MessageError("bad_schema", f"{where} = {number} is not finite or outside [{low}, {bound}]")
    return number


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _require(data: dict, key: str, kind: type, where: str):  # noqa: ANN202 - returns `kind`
    value = data.get(key)
    if not isinstance(value, kind):
        raise MessageError("bad_schema", f"{where}.{key} is missing or not a {kind.__name__}")
    return value


def operator_frame_from_message(message: FrameMessage, t_s: float) -> OperatorFrame:
    """Re-express a validated page frame in the operator frame (x forward, y left, z up; wxyz)."""
    return OperatorFrame(
        t_s=t_s,
        sequence=message.seq,
        source="webxr",
        head=_pose(message.head_xyz_m, message.head_quat_xyzw),
        left=_controller(message.left),
        right=_controller(message.right),
    )


def _pose(xyz_m: np.ndarray, quat_xyzw: np.ndarray) -> Pose:
    position_m, quat_wxyz = operator_from_webxr(xyz_m, wxyz_from_xyzw(quat_xyzw))
    return Pose(position_m=position_m, quat_wxyz=quat_wxyz)


def _controller(hand: WebXRHand | None) -> ControllerInput | None:
    if hand is None:
        return None
    hand_joints = None
    if hand.hand_xyz_quat_xyzw is not None:
        joints = hand.hand_xyz_quat_xyzw  # (25, 7) WebXR, xyzw
        position_m, quat_wxyz = operator_from_webxr(joints[:, :3], wxyz_from_xyzw(joints[:, 3:]))
        hand_joints = np.concatenate([position_m, quat_wxyz], axis=1)  # (25, 7) operator, wxyz
        assert hand_joints.shape == (HAND_JOINT_COUNT, 7)
    if hand.grip_xyz_m is not None and hand.grip_quat_xyzw is not None:
        grip = _pose(hand.grip_xyz_m, hand.grip_quat_xyzw)
    else:
        assert hand_joints is not None  # _parse_hand returns None when neither is tracked
        grip = Pose(position_m=hand_joints[0, :3].copy(), quat_wxyz=hand_joints[0, 3:].copy())  # the wrist
    values = hand.button_values
    return ControllerInput(
        grip=grip,
        trigger=values[0] if len(values) > 0 else 0.0,  # xr-standard: buttons[0] trigger, [1] squeeze
        squeeze=values[1] if len(values) > 1 else 0.0,
        buttons=hand.buttons_pressed,
        axes=hand.axes,
        hand_joints=hand_joints,
    )
