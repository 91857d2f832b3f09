"""Close viser's cross-site WebSocket hole: refuse handshakes whose ``Origin`` is not the console itself.

viser (1.1.1) accepts a WebSocket from any Origin, so any web page the operator visits could open a
socket to the console on localhost and press its buttons (cross-site WebSocket hijacking). viser hands one
``process_request`` function to ``websockets``' ``serve()`` and offers no hook, so we wrap that call
for viser's module only: a browser handshake passes only when its ``Origin`` names the same host:port
the browser connected to (the ``Host`` header) *and* that host is one of ours (loopback names, the bound
host, the LAN address when bound to all interfaces). The second rule stops DNS rebinding, where a foreign
name is made to resolve to 127.0.0.1. Clients without an ``Origin`` are not browsers and so cannot be
driven by a foreign page; they are still locked out of robot motion by the control token
(see ``console.access``).
"""

from __future__ import annotations

import http
import threading
from collections.abc import Callable
from typing import Any
from urllib.parse import urlsplit

import viser.infra._infra as _viser_infra

_installed = threading.Lock()
_rejected_count = 0
_LOOPBACK_NAMES = frozenset({"127.0.0.1", "localhost", "::1", "[::1]"})
_allowed_hostnames: set[str] = set(_LOOPBACK_NAMES)


def allow_hostnames(names: tuple[str, ...]) -> None:
    """Add host names (as they appear in URLs) that the console is reached by, e.g. its LAN address."""
    _allowed_hostnames.update(n.lower().strip("[]") for n in names)


def origin_allowed(origin: str | None, host_header: str | None) -> bool:
    """Same-origin rule for a WebSocket handshake, restricted to our own host names."""
    if origin is None:
        return True
    if not host_header:
        return False
    parts = urlsplit(origin)
    hostname = (parts.hostname or "").lower()
    ours = hostname in _allowed_hostnames or hostname in {n.strip("[]") for n in _LOOPBACK_NAMES}
    return parts.scheme in ("http", "https") and parts.netloc.lower() == host_header.lower() and ours


def rejected_handshakes() -> int:
    return _rejected_count


def _guarded_process_request(inner: Callable[..., Any] | None) -> Callable[..., Any]:
    def process_request(connection: Any, request: Any) -> Any:
        global _rejected_count
        is_websocket = request.headers.get("Upgrade", "").lower() == "websocket"
        if is_websocket and not origin_allowed(request.headers.get("Origin"), request.headers.get("Host")):
            _rejected_count += 1
            return connection.respond(http.HTTPStatus.FORBIDDEN, "Origin not allowed for the Teleop Studio console\n")
        return inner(connection, request) if inner is not None else None

    return process_request


class _Delegate:
    """A module stand-in: the given overrides, everything else from the real module."""

    def __init__(self, real: Any, **overrides: Any):
        self._real = real
        self.__dict__.update(overrides)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._real, name)


def install_viser_origin_guard() -> None:
    """Idempotently wrap viser's ``serve()`` call; must run before any ``ViserServer`` starts."""
    with _installed:
        if isinstance(_viser_infra.websockets, _Delegate):
            return
        real = _viser_infra.websockets
        real_serve = real.asyncio.server.serve

        def serve(*args: Any, process_request: Callable[..., Any] | None = None, **kwargs: Any) -> Any:
            return real_serve(*args, process_request=_guarded_process_request(process_request), **kwargs)

        server = _Delegate(real.asyncio.server, serve=serve)
        _viser_infra.websockets = _Delegate(real, asyncio=_Delegate(real.asyncio, server=server))  # type: ignore[assignment]
