"""The headset gateway over real sockets (no browser): security, conversion, malformed input, bursts, TLS."""

from __future__ import annotations

import json
import ssl
import stat
import time
import urllib.error
import urllib.request
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import ClientConnection, connect
from websockets.sync.connection import Connection
from websockets.typing import Origin

from teleop_studio.operators.webxr_gateway import HeadsetStatus, WebXRGateway, WebXRGatewayConfig
from teleop_studio.types import OperatorFrame

IDENTITY_XYZW = [0.0, 0.0, 0.0, 1.0]


@pytest.fixture
def gateway() -> Iterator[WebXRGateway]:
    status = HeadsetStatus(deadman_held=True, estop_latched=False, hold_reason=None)
    with WebXRGateway(status_provider=lambda: status) as gw:
        yield gw


def origin_of(gw: WebXRGateway) -> Origin:
    return Origin(f"{gw.scheme}://127.0.0.1:{gw.port}")


def open_client(gw: WebXRGateway, role: str = "control", **kwargs) -> ClientConnection:
    ws = connect(gw.ws_url, origin=origin_of(gw), open_timeout=5, max_queue=None, **kwargs)  # never stop reading
    ws.send(json.dumps({"type": "hello", "token": gw.token, "role": role}))
    assert recv_type(ws, "welcome")["role"] in ("control", "viewer")
    return ws


def recv_type(ws: Connection, kind: str, timeout_s: float = 3.0) -> dict:
    """The next message of ``kind``, skipping the 10 Hz status messages in between."""
    deadline = time.monotonic() + timeout_s
    while True:
        message = json.loads(ws.recv(timeout=max(0.01, deadline - time.monotonic())))
        if message["type"] == kind:
            return message


def frame(seq: int, right_p: list[float] | None = None, squeeze: float = 1.0, **overrides) -> dict:
    message = {
        "type": "frame",
        "seq": seq,
        "t_ms": 1000.0 + seq,
        "visibility": "visible",
        "head": {"p": [0.0, 1.6, -0.5], "q": IDENTITY_XYZW},
        "left": None,
        "right": {
            "grip": {"p": right_p or [0.2, 1.2, -0.3], "q": IDENTITY_XYZW},
            "buttons": [{"pressed": False, "value": 0.25}, {"pressed": squeeze > 0.5, "value": squeeze}],
            "axes": [0.0, 0.0, 0.1, -0.2],
            "hand": None,
        },
    }
    message.update(overrides)
    return message


def wait_for_frame(gw: WebXRGateway, seq: int, timeout_s: float = 3.0) -> OperatorFrame:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        latest = gw.latest()
        if latest is not None and latest.sequence == seq:
            return latest
        time.sleep(0.005)
    raise AssertionError(f"frame {seq} never reached the slot; latest is {gw.latest()}")


def wait_until(condition: Callable[[], bool], timeout_s: float = 3.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "condition not met in time"
        time.sleep(0.005)


# ---- security ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("origin", ["http://evil.example", "http://127.0.0.1:1", "https://localhost", None])
def test_foreign_or_missing_origin_is_refused(gateway: WebXRGateway, origin: str | None) -> None:
    with pytest.raises(InvalidStatus) as err:
        connect(gateway.ws_url + f"?token={gateway.token}", origin=origin, open_timeout=5)  # type: ignore[arg-type]
    assert err.value.response.status_code == 403
    assert gateway.stats().connections_refused == 1


def test_localhost_origin_is_an_equivalent_of_127_0_0_1(gateway: WebXRGateway) -> None:
    with connect(gateway.ws_url + f"?token={gateway.token}", origin=Origin(f"http://localhost:{gateway.port}")) as ws:
        ws.send(json.dumps({"type": "hello"}))
        assert recv_type(ws, "welcome")["role"] == "control"


def test_wrong_token_in_url_is_refused(gateway: WebXRGateway) -> None:
    with pytest.raises(InvalidStatus) as err:
        connect(gateway.ws_url + "?token=guess", origin=origin_of(gateway), open_timeout=5)
    assert err.value.response.status_code == 403


@pytest.mark.parametrize("hello", [{"type": "hello"}, {"type": "hello", "token": "guess"}, frame(0)])
def test_missing_or_wrong_token_in_hello_closes_the_connection(gateway: WebXRGateway, hello: dict) -> None:
    with connect(gateway.ws_url, origin=origin_of(gateway)) as ws:
        ws.send(json.dumps(hello))
        with pytest.raises(ConnectionClosed) as err:
            recv_type(ws, "welcome")
    assert err.value.rcvd is not None and err.value.rcvd.code == 1008
    assert gateway.latest() is None


def test_token_in_url_authenticates_without_token_in_hello(gateway: WebXRGateway) -> None:
    with connect(gateway.ws_url + f"?token={gateway.token}", origin=origin_of(gateway)) as ws:
        ws.send(json.dumps({"type": "hello", "role": "control"}))
        assert recv_type(ws, "welcome")["role"] == "control"


# ---- conversion ---------------------------------------------------------------------------------------


def test_frames_arrive_in_the_operator_frame(gateway: WebXRGateway) -> None:
    half = np.sqrt(0.5)
    yaw_left_xyzw = [0.0, half, 0.0, half]  # +90 deg about WebXR's up axis (+y): turned to the left
    hand = [[0.1 * i, 1.0, -0.4, *IDENTITY_XYZW] for i in range(25)]
    message = frame(7, right_p=[0.2, 1.2, -0.3], squeeze=0.9)
    message["right"]["grip"]["q"] = yaw_left_xyzw
    message["right"]["hand"] = hand
    with open_client(gateway) as ws:
        t_before = time.monotonic()
        ws.send(json.dumps(message))
        received = wait_for_frame(gateway, 7)
    assert received.source == "webxr" and t_before <= received.t_s <= time.monotonic()
    np.testing.assert_allclose(received.head.position_m, [0.5, 0.0, 1.6], atol=1e-12)  # -z forward -> +x
    np.testing.assert_allclose(received.head.quat_wxyz, [1, 0, 0, 0], atol=1e-12)
    right = received.right
    assert right is not None and received.left is None
    np.testing.assert_allclose(right.grip.position_m, [0.3, -0.2, 1.2], atol=1e-12)  # WebXR +x right -> -y
    np.testing.assert_allclose(right.grip.quat_wxyz, [half, 0, 0, half], atol=1e-12)  # yaw about operator +z
    assert right.trigger == 0.25 and right.squeeze == 0.9
    assert right.buttons == (False, True) and right.axes == (0.0, 0.0, 0.1, -0.2)
    assert right.hand_joints is not None and right.hand_joints.shape == (25, 7)
    np.testing.assert_allclose(right.hand_joints[3], [0.4, -0.3, 1.0, 1, 0, 0, 0], atol=1e-12)


def test_moving_the_controller_forward_increases_operator_x(gateway: WebXRGateway) -> None:
    with open_client(gateway) as ws:
        ws.send(json.dumps(frame(0, right_p=[0.0, 1.0, -0.3])))
        x0 = wait_for_frame(gateway, 0).right.grip.position_m[0]  # type: ignore[union-attr]
        ws.send(json.dumps(frame(1, right_p=[0.0, 1.0, -0.4])))
        x1 = wait_for_frame(gateway, 1).right.grip.position_m[0]  # type: ignore[union-attr]
    assert x1 - x0 == pytest.approx(0.1)


def test_hidden_frames_and_pause_do_not_reach_the_slot(gateway: WebXRGateway) -> None:
    with open_client(gateway) as ws:
        ws.send(json.dumps(frame(1)))
        wait_for_frame(gateway, 1)
        ws.send(json.dumps(frame(2, visibility="hidden")))
        wait_until(lambda: gateway.stats().frames_not_visible == 1)
        ws.send(json.dumps({"type": "pause", "reason": "page hidden"}))
        wait_until(lambda: gateway.stats().pauses == 1)
    assert gateway.latest().sequence == 1  # type: ignore[union-attr]
    assert gateway.stats().frames_not_visible == 1 and gateway.stats().pauses == 1


def test_status_carries_the_providers_state_and_the_role(gateway: WebXRGateway) -> None:
    with open_client(gateway) as ws:
        status = recv_type(ws, "status")
    assert status == {
        "type": "status",
        "role": "control",
        "controller_present": True,
        "deadman_held": True,
        "estop_latched": False,
        "hold_reason": None,
    }


def test_a_failing_status_provider_shows_a_hold_and_the_gateway_lives_on() -> None:
    def broken() -> HeadsetStatus:
        raise RuntimeError("control loop gone")

    with WebXRGateway(status_provider=broken) as gw, open_client(gw) as ws:
        assert "control loop gone" in recv_type(ws, "status")["hold_reason"]
        ws.send(json.dumps(frame(3)))
        wait_for_frame(gw, 3)


# ---- malformed input -----------------------------------------------------------------------------------


def _with(path: tuple, value: object) -> dict:
    message = frame(5)
    target = message
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return message


MALFORMED = {
    "random bytes as text": "\x8f\x00garbage{{",
    "binary": b"\x00\x01\x02\xff" * 16,
    "not an object": "[1, 2, 3]",
    "unknown type": json.dumps({"type": "teleport"}),
    "NaN token": json.dumps(frame(5)).replace('"t_ms": 1005.0', '"t_ms": NaN'),
    "Infinity token": json.dumps(frame(5)).replace("-0.5]", "-Infinity]"),
    "1e400": json.dumps(frame(5)).replace("-0.5]", "-1e400]"),
    "huge int": json.dumps(frame(5)).replace("-0.5]", "-" + "9" * 500 + "]"),
    "position out of range": json.dumps(_with(("head", "p"), [0.0, 1e6, 0.0])),
    "short position": json.dumps(_with(("head", "p"), [0.0, 1.6])),
    "string position": json.dumps(_with(("head", "p"), ["0", "1", "2"])),
    "bool coordinate": json.dumps(_with(("head", "p"), [True, 1.0, 2.0])),
    "non-unit quaternion": json.dumps(_with(("head", "q"), [0.0, 0.0, 0.0, 2.0])),
    "missing head": json.dumps({k: v for k, v in frame(5).items() if k != "head"}),
    "missing seq": json.dumps({k: v for k, v in frame(5).items() if k != "seq"}),
    "negative seq": json.dumps(frame(-1)),
    "hand of 24 joints": json.dumps(_with(("right", "hand"), [[0, 1, 0, 0, 0, 0, 1]] * 24)),
    "hand joint of 6 numbers": json.dumps(_with(("right", "hand"), [[0, 1, 0, 0, 0, 1]] * 25)),
    "button value 2": json.dumps(_with(("right", "buttons"), [{"pressed": True, "value": 2.0}])),
    "button without pressed": json.dumps(_with(("right", "buttons"), [{"value": 1.0}])),
    "huge axes array": json.dumps(_with(("right", "axes"), [0.0] * 5000)),
    "over 64 KiB": json.dumps(_with(("right", "axes"), [0.0] * 30000)),
    "bad visibility": json.dumps(frame(5, visibility="maybe")),
    "deep nesting": "[" * 100000 + "]" * 100000,
}


@pytest.mark.parametrize("raw", MALFORMED.values(), ids=MALFORMED.keys())
def test_malformed_messages_are_dropped_with_an_error_reply(gateway: WebXRGateway, raw: str | bytes) -> None:
    with open_client(gateway) as ws:
        ws.send(raw)
        error = recv_type(ws, "error")
        assert error["code"] and error["message"]
        ws.send(json.dumps(frame(6)))
        wait_for_frame(gateway, 6)  # the same connection still works
    assert gateway.stats().messages_malformed == 1
    assert gateway.stats().frames_accepted == 1


def test_a_message_over_the_socket_limit_closes_only_that_connection(gateway: WebXRGateway) -> None:
    with open_client(gateway) as ws:
        ws.send("x" * (2 * 1024 * 1024))
        with pytest.raises(ConnectionClosed):
            recv_type(ws, "error")
    with open_client(gateway) as ws:
        ws.send(json.dumps(frame(8)))
        wait_for_frame(gateway, 8)


def test_a_burst_of_10000_frames_keeps_the_latest_and_the_gateway_responsive(gateway: WebXRGateway) -> None:
    count = 10_000
    raw = [json.dumps(frame(seq, right_p=[0.0, 1.0, -0.3 - seq * 1e-5])) for seq in range(count)]
    t0 = time.monotonic()
    with open_client(gateway) as ws:
        for message in raw:
            ws.send(message)
        latest = wait_for_frame(gateway, count - 1, timeout_s=10.0)
    elapsed_s = time.monotonic() - t0
    np.testing.assert_allclose(latest.right.grip.position_m[0], 0.3 + (count - 1) * 1e-5)  # type: ignore[union-attr]
    stats = gateway.stats()
    assert stats.frames_accepted + stats.frames_superseded == count and stats.frames_malformed == 0
    assert elapsed_s < 10.0
    with open_client(gateway) as ws:  # a fresh client is served at once
        assert recv_type(ws, "status", timeout_s=1.0)["role"] == "control"


# ---- the control lease -------------------------------------------------------------------------------


def test_second_control_client_is_a_viewer_whose_frames_are_ignored(gateway: WebXRGateway) -> None:
    with open_client(gateway) as first, open_client(gateway) as second:
        assert recv_type(second, "status")["role"] == "viewer"
        second.send(json.dumps(frame(11)))
        assert recv_type(second, "error")["code"] == "not_controller"
        second.send(json.dumps({"type": "take_control"}))
        assert recv_type(second, "error")["code"] == "not_controller"
        first.send(json.dumps(frame(12)))
        wait_for_frame(gateway, 12)
        assert gateway.stats().frames_from_viewers == 1
        first.close()  # the lease goes with the connection
        deadline = time.monotonic() + 3
        while recv_type(second, "status")["controller_present"] and time.monotonic() < deadline:
            pass
        second.send(json.dumps({"type": "take_control"}))
        while recv_type(second, "status")["role"] != "control" and time.monotonic() < deadline:
            pass
        second.send(json.dumps(frame(13)))
        wait_for_frame(gateway, 13)


# ---- static files and TLS ------------------------------------------------------------------------------


def test_static_files_are_served_and_nothing_else(gateway: WebXRGateway) -> None:
    base = f"http://127.0.0.1:{gateway.port}"
    with urllib.request.urlopen(f"{base}/?token={gateway.token}", timeout=5) as response:
        assert b"Enter VR" in response.read()
        assert response.headers["Referrer-Policy"] == "no-referrer"
    with urllib.request.urlopen(f"{base}/headset.js", timeout=5) as response:
        assert response.headers["Content-Type"].startswith(("text/javascript", "application/javascript"))
    for path in ["/../pyproject.toml", "/%2e%2e/pyproject.toml", "/nothing.html", "/static/headset.js"]:
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(base + path, timeout=5)
        assert err.value.code == 404


def test_tls_serves_with_the_per_install_certificate(tmp_path) -> None:
    config = WebXRGatewayConfig(tls=True, tls_dir=tmp_path / "tls")
    with WebXRGateway(config) as gw:
        files = gw.tls_files
        assert files is not None and gw.ws_url.startswith("wss://") and gw.url.startswith("https://")
        assert stat.S_IMODE(files.server_key.stat().st_mode) == 0o600
        assert stat.S_IMODE((files.ca_cert.parent / "ca.key").stat().st_mode) == 0o600
        client_context = ssl.create_default_context(cafile=str(files.ca_cert))
        with open_client(gw, ssl=client_context) as ws:
            ws.send(json.dumps(frame(21)))
            wait_for_frame(gw, 21)
        with urllib.request.urlopen(gw.url, context=client_context, timeout=5) as response:
            assert b"Enter VR" in response.read()
        with pytest.raises(ssl.SSLError):
            connect(gw.ws_url, origin=origin_of(gw), ssl=ssl.create_default_context(), open_timeout=5)
    ca_before = files.ca_cert.read_bytes()
    with WebXRGateway(config) as gw:  # the second run reuses the install's CA and server certificate
        assert gw.tls_files is not None and gw.tls_files.ca_cert.read_bytes() == ca_before


def test_config_rejects_bad_values_with_the_fix() -> None:
    from teleop_studio.operators.webxr_gateway import GatewayError

    with pytest.raises(GatewayError, match="port=0|0 to pick"):
        WebXRGatewayConfig(port=70000)
    with pytest.raises(GatewayError, match="https://host:port"):
        WebXRGatewayConfig(extra_origins=("evil.example",))
