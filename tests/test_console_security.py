"""The console's own doors: viser's WebSocket refuses foreign Origins, and control needs the run's token."""

from __future__ import annotations

import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect
from websockets.typing import Origin, Subprotocol

from teleop_studio.console.access import ControlAccess
from teleop_studio.console.viser_guard import install_viser_origin_guard, origin_allowed, rejected_handshakes
from teleop_studio.errors import TeleopError


@pytest.fixture(scope="module")
def server():
    install_viser_origin_guard()
    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield srv
    srv.stop()


def _connect(port: int, origin: str | None):
    return connect(
        f"ws://127.0.0.1:{port}",
        origin=Origin(origin) if origin else None,
        subprotocols=[Subprotocol(f"viser-v{viser.__version__}")],
        open_timeout=5,
    )


def test_foreign_origin_is_refused_and_same_origin_accepted(server) -> None:
    port = server.get_port()
    before = rejected_handshakes()
    for origin in ("https://evil.example", f"http://127.0.0.1:{port + 1}", "null"):
        with pytest.raises(InvalidStatus) as info:
            _connect(port, origin)
        assert info.value.response.status_code == 403
    assert rejected_handshakes() == before + 3
    with _connect(port, f"http://127.0.0.1:{port}") as ws:
        assert ws.recv(timeout=5)  # viser starts sending the scene


def test_origin_rule() -> None:
    assert origin_allowed(None, "127.0.0.1:8080")  # not a browser: no page can drive it
    assert origin_allowed("http://127.0.0.1:8080", "127.0.0.1:8080")
    assert not origin_allowed("http://localhost:8080", "127.0.0.1:8080")
    assert not origin_allowed("http://127.0.0.1:8080", None)
    assert not origin_allowed("file://", "127.0.0.1:8080")
    # DNS rebinding: a foreign name resolved to 127.0.0.1 matches its own Host header but is not ours.
    assert not origin_allowed("http://rebind.evil.example:8080", "rebind.evil.example:8080")
    assert origin_allowed("http://localhost:8080", "localhost:8080")


def test_control_needs_the_token_and_is_exclusive() -> None:
    access = ControlAccess("a-token-of-enough-length")
    assert "wrong token" in access.try_unlock(1, "guess")
    assert not access.may_control(1) and not access.may_control(None)
    assert access.try_unlock(1, "a-token-of-enough-length") == "you hold control"
    assert "another console" in access.try_unlock(2, "a-token-of-enough-length")
    assert access.may_control(1) and not access.may_control(2)
    access.release(1)
    assert access.try_unlock(2, " a-token-of-enough-length ") == "you hold control"
    with pytest.raises(TeleopError):
        ControlAccess("short")
