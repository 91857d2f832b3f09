"""The headset gateway: serves the WebXR page (``static/``) and takes its frames over a WebSocket.

Security (viser has none of this, so the headset never talks to viser):

- The WebSocket handshake must carry an ``Origin`` equal to one of the gateway's own origins
  (``scheme://host:port`` for the bound host, ``localhost``, ``127.0.0.1``, ``[::1]``, and the LAN IP and
  hostname when bound to all interfaces) or one in ``extra_origins``; anything else (or no Origin) -> 403.
- A per-run token (``secrets.token_urlsafe``) travels in the page URL (``/?token=...``) and either in the
  WebSocket URL (``/ws?token=...``; wrong -> 403) or in the ``hello`` message (wrong -> close 1008).
- ``tls=True`` serves HTTPS/WSS with a per-install CA and server certificate (see ``_webxr_tls``).
- One client holds the control lease; the others are viewers whose frames are ignored.

Messages, page -> gateway (JSON text, <= 64 KiB; positions metres and quaternions xyzw, in WebXR's
``local-floor`` space: y up, -z forward):

- ``{"type": "hello", "token": str (optional if in the URL), "role": "control" | "viewer"}``: first message.
- ``{"type": "frame", "seq": int >= 0, "t_ms": performance.now(), "visibility": "visible" | ...,
  "head": {"p": [x, y, z], "q": [x, y, z, w]}, "left": HAND | null, "right": HAND | null}`` where
  ``HAND = {"grip": {"p", "q"} | null, "buttons": [{"pressed": bool, "value": 0..1}, ...],
  "axes": [-1..1, ...], "hand": [[x, y, z, qx, qy, qz, qw] * 25] | null}`` (xr-standard button order:
  0 trigger, 1 squeeze; hand joints in WebXR Hand Input order). Only ``visible`` frames reach the slot.
- ``{"type": "pause", "reason": str}``: the page hid or the session ended; it sends nothing more until it
  resumes, so the control loop's stale-stream watchdog holds the arm.
- ``{"type": "take_control"}`` (granted only while nobody holds the lease), ``{"type": "release_control"}``.

Gateway -> page:

- ``{"type": "welcome", "role": "control" | "viewer"}`` after a valid ``hello``.
- ``{"type": "status", "role", "controller_present", "deadman_held", "estop_latched", "hold_reason"}``
  at ``status_hz`` and at once when the role changes.
- ``{"type": "error", "code": str, "message": str}`` for a dropped message (rate-limited per client).

Frames are processed latest-sample style: the socket reader only decodes JSON and keeps the newest
frame per client; validation and conversion run on that one, so a burst costs one conversion, not N
(``frames_superseded`` counts the rest). Accepted frames become :class:`OperatorFrame` s (``source="webxr"``,
``t_s`` = ``time.monotonic()`` at receipt, ``sequence`` = the page's ``seq``) written into ``slot``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import mimetypes
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from http import HTTPStatus
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from websockets.asyncio.server import Server, ServerConnection, broadcast, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

from teleop_studio.errors import TeleopError
from teleop_studio.net import reachable_hosts
from teleop_studio.operators._webxr_messages import (
    MAX_MESSAGE_BYTES,
    Hello,
    MessageError,
    Pause,
    ReleaseControl,
    Role,
    TakeControl,
    decode_message,
    operator_frame_from_message,
    parse_client_message,
)
from teleop_studio.operators._webxr_tls import TlsFiles, ensure_certificates
from teleop_studio.operators.source import LatestFrameSlot, OperatorSource
from teleop_studio.types import OperatorFrame

__all__ = [
    "GatewayError",
    "GatewayStats",
    "HeadsetStatus",
    "WebXRGateway",
    "WebXRGatewayConfig",
    "no_control_loop_status",
]

log = logging.getLogger(__name__)

WS_PATH = "/ws"
STATIC_DIR = Path(__file__).resolve().parents[2] / "static"
STATIC_SUFFIXES = {".html", ".js", ".css", ".svg", ".png", ".ico", ".json"}
HELLO_TIMEOUT_S = 5.0
HANDSHAKE_TIMEOUT_S = 5.0
SHUTDOWN_GRACE_S = 1.0
ERROR_REPLIES_PER_S = 20.0  # token bucket per client, so a flood of bad frames can't flood us back
WRITE_BUFFER_LIMIT_BYTES = 256 * 1024  # beyond this a client isn't reading; skip sends to it
SOCKET_MAX_BYTES = 1024 * 1024  # larger messages close the connection (1009); 64 KiB..1 MiB get an error reply
CLOSE_POLICY_VIOLATION = 1008
SECURITY_HEADERS = {
    "Cache-Control": "no-store",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",  # the page URL carries the token
    "Content-Security-Policy": (
        "default-src 'self'; img-src 'self' data:; connect-src 'self' ws: wss:; frame-ancestors 'none'"
    ),
}


class GatewayError(TeleopError):
    """The headset gateway could not start, or was used in the wrong state."""


@dataclass(frozen=True)
class HeadsetStatus:
    """What the headset page shows the operator; supplied by the control loop's owner."""

    deadman_held: bool
    estop_latched: bool
    hold_reason: str | None  # None while the arm follows the operator


def no_control_loop_status() -> HeadsetStatus:
    return HeadsetStatus(deadman_held=False, estop_latched=False, hold_reason="no control loop attached")


@dataclass(frozen=True)
class WebXRGatewayConfig:
    """``host``: 127.0.0.1 keeps the gateway local (use ``adb reverse`` for a Quest); 0.0.0.0 opens the LAN.
    ``port``: 0 picks a free one (read ``WebXRGateway.port``)."""

    host: str = "127.0.0.1"
    port: int = 0
    tls: bool = False
    tls_dir: Path | None = None  # None: ~/.config/teleop_studio/tls (see _webxr_tls.default_tls_dir)
    extra_origins: tuple[str, ...] = ()  # e.g. ("https://my-laptop.lan:8443",) behind a reverse proxy
    status_hz: float = 10.0

    def __post_init__(self) -> None:
        if not 0 <= self.port <= 65535:
            raise GatewayError(f"port {self.port} is outside 0..65535; use 0 to pick a free port")
        if not 0.5 <= self.status_hz <= 100.0:
            raise GatewayError(f"status_hz {self.status_hz} is outside 0.5..100; 10 is plenty for a status line")
        for origin in self.extra_origins:
            parts = urlsplit(origin)
            if parts.scheme not in ("http", "https") or not parts.netloc or parts.path not in ("", "/"):
                raise GatewayError(f"extra origin {origin!r} must look like 'https://host:port' (no path)")


@dataclass(frozen=True)
class GatewayStats:
    """Counters since start. Written only by the gateway's event-loop thread; a snapshot may be mid-update."""

    connections_refused: int = 0
    clients: int = 0
    frames_accepted: int = 0
    frames_malformed: int = 0
    frames_superseded: int = 0
    frames_from_viewers: int = 0
    frames_not_visible: int = 0
    messages_malformed: int = 0  # any message dropped as malformed, frames included
    pauses: int = 0
    sends_skipped: int = 0


@dataclass(eq=False)
class _Client:
    ws: ServerConnection
    role: Role = "viewer"
    paused: bool = False
    pending: tuple[dict, float] | None = None  # newest undecoded frame and its receipt time
    frame_ready: asyncio.Event = field(default_factory=asyncio.Event)
    error_budget: float = ERROR_REPLIES_PER_S
    error_budget_t: float = field(default_factory=time.monotonic)


class WebXRGateway(OperatorSource):
    """HTTP + WebSocket server for the headset page, in its own thread; an ``OperatorSource``.

    ``status_provider`` is called from the gateway's thread at ``status_hz``: it must be cheap and
    thread-safe (e.g. read a few fields the control loop publishes under its lock).
    """

    name = "webxr"

    def __init__(
        self,
        config: WebXRGatewayConfig | None = None,
        *,
        status_provider: Callable[[], HeadsetStatus] = no_control_loop_status,
        slot: LatestFrameSlot | None = None,
        static_dir: Path = STATIC_DIR,
    ) -> None:
        self.config = config or WebXRGatewayConfig()
        self.slot = slot or LatestFrameSlot()
        self.token = secrets.token_urlsafe(24)
        self._status_provider = status_provider
        self._static_dir = Path(static_dir)
        self._stats = {f.name: 0 for f in fields(GatewayStats)}
        self._clients: set[_Client] = set()
        self._controller: _Client | None = None
        self._origins: frozenset[str] = frozenset()
        self._hosts: tuple[str, ...] = ()
        self._port = 0
        self._tls_files: TlsFiles | None = None
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._startup_error: BaseException | None = None
        self._status_failures = 0

    # ---- lifecycle (called from the owner's thread) -------------------------------------------------
    def start(self, timeout_s: float = 10.0) -> WebXRGateway:
        if self._thread is not None:
            raise GatewayError("the gateway is already started; create a new WebXRGateway to serve again")
        if not (self._static_dir / "headset.html").is_file():
            raise GatewayError(f"no headset page at {self._static_dir / 'headset.html'}; pass static_dir=")
        self._hosts = reachable_hosts(self.config.host)
        if self.config.tls:
            self._tls_files = ensure_certificates([h.strip("[]") for h in self._hosts], self.config.tls_dir)
        ready = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(ready,), name="webxr-gateway", daemon=True)
        self._thread.start()
        if not ready.wait(timeout_s):
            raise GatewayError(f"the gateway did not start within {timeout_s} s")
        if self._startup_error is not None:
            self._thread.join()
            raise GatewayError(
                f"cannot serve on {self.config.host}:{self.config.port} ({self._startup_error}); "
                "pick another port, or port=0 for a free one"
            ) from self._startup_error
        for url in self.headset_urls:
            log.info("headset page: %s", url)
        return self

    def close(self) -> None:
        if self._loop is not None and self._stop is not None and self._thread is not None:
            with contextlib.suppress(RuntimeError):  # loop already closed
                self._loop.call_soon_threadsafe(self._stop.set)
            self._thread.join(timeout=5.0)

    def __enter__(self) -> WebXRGateway:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- OperatorSource ----------------------------------------------------------------------------
    def latest(self) -> OperatorFrame | None:
        return self.slot.latest()

    def wait_new(self, timeout_s: float) -> bool:
        return self.slot.wait_new(timeout_s)

    # ---- what the owner shows the operator ---------------------------------------------------------
    @property
    def port(self) -> int:
        return self._port

    @property
    def scheme(self) -> str:
        return "https" if self.config.tls else "http"

    @property
    def origins(self) -> frozenset[str]:
        return self._origins

    @property
    def headset_urls(self) -> tuple[str, ...]:
        """Page URLs with the token: loopback first (with ``adb reverse``), then LAN ones if bound there."""
        return tuple(f"{self.scheme}://{host}:{self._port}/?token={self.token}" for host in self._hosts)

    @property
    def url(self) -> str:
        return self.headset_urls[0]

    @property
    def ws_url(self) -> str:
        """The WebSocket endpoint on loopback, without the token."""
        return f"{'wss' if self.config.tls else 'ws'}://{self._hosts[0]}:{self._port}{WS_PATH}"

    @property
    def tls_files(self) -> TlsFiles | None:
        """The certificates in use (``ca_cert`` is what a headset or a test client trusts)."""
        return self._tls_files

    def stats(self) -> GatewayStats:
        return GatewayStats(**self._stats)

    # ---- the event-loop thread ---------------------------------------------------------------------
    def _run(self, ready: threading.Event) -> None:
        self._loop = asyncio.new_event_loop()
        try:
            self._loop.run_until_complete(self._serve(ready))
        except BaseException as exc:  # reported to start(); the thread ends either way
            self._startup_error = exc
            ready.set()
        finally:
            self._loop.close()

    async def _serve(self, ready: threading.Event) -> None:
        self._stop = asyncio.Event()
        server = await serve(
            self._handle,
            self.config.host,
            self.config.port,
            process_request=self._process_request,
            ssl=self._tls_files.server_context() if self._tls_files else None,
            max_size=SOCKET_MAX_BYTES,
            open_timeout=HANDSHAKE_TIMEOUT_S,
            server_header=None,
        )
        self._port = _bound_port(server)
        self._origins = self._own_origins()
        ready.set()
        status_task = asyncio.create_task(self._push_status())
        await self._stop.wait()
        status_task.cancel()
        server.close()
        try:
            await asyncio.wait_for(server.wait_closed(), SHUTDOWN_GRACE_S)
        except TimeoutError:
            # After an HTTP answer websockets waits for the client to hang up; one that never does
            # (a browser's keep-alive, a test holding a response) must not hold up shutdown.
            for connection in list(server.handlers):
                connection.transport.abort()
            await server.wait_closed()

    def _own_origins(self) -> frozenset[str]:
        default_port = 443 if self.config.tls else 80
        origins = set(self.config.extra_origins)
        for host in {*self._hosts, "localhost", "127.0.0.1", "[::1]"}:
            origins.add(f"{self.scheme}://{host}:{self._port}")
            if self._port == default_port:  # browsers leave the default port out of Origin
                origins.add(f"{self.scheme}://{host}")
        return frozenset(o.rstrip("/") for o in origins)

    def _process_request(self, connection: ServerConnection, request: Request) -> Response | None:
        path, _, query = request.path.partition("?")
        if path == WS_PATH:
            return self._check_handshake(connection, request, query)
        return self._static_response(connection, path)

    def _check_handshake(self, connection: ServerConnection, request: Request, query: str) -> Response | None:
        origin = request.headers.get("Origin")
        if origin not in self._origins:
            self._count("connections_refused")
            log.warning("refused a WebSocket handshake from Origin %r", origin)
            return connection.respond(HTTPStatus.FORBIDDEN, "Origin not allowed: open the page from this gateway\n")
        token = parse_qs(query).get("token")
        if token is not None and not secrets.compare_digest(token[0].encode(), self.token.encode()):
            self._count("connections_refused")
            return connection.respond(HTTPStatus.FORBIDDEN, "wrong token: open the URL the gateway printed\n")
        return None

    def _static_response(self, connection: ServerConnection, path: str) -> Response:
        name = "headset.html" if path in ("/", "") else path.lstrip("/")
        file = self._static_dir / name
        # Only plain files directly in static/: no subpaths, so no traversal to judge.
        if "/" in name or "\\" in name or file.suffix not in STATIC_SUFFIXES or not file.is_file():
            return connection.respond(HTTPStatus.NOT_FOUND, "not found\n")
        content_type = mimetypes.guess_type(name)[0] or "application/octet-stream"
        if content_type.startswith("text/") or name.endswith(".js"):
            content_type += "; charset=utf-8"
        headers = Headers({"Content-Type": content_type, **SECURITY_HEADERS})
        body = file.read_bytes()
        headers["Content-Length"] = str(len(body))
        return Response(HTTPStatus.OK.value, "OK", headers, body)

    async def _handle(self, ws: ServerConnection) -> None:
        client = _Client(ws)
        if not await self._greet(client):
            return
        self._clients.add(client)
        self._stats["clients"] = len(self._clients)
        processor = asyncio.create_task(self._process_frames(client))
        try:
            async for raw in ws:
                self._on_message(client, raw, time.monotonic())
        except ConnectionClosed:
            pass
        finally:
            processor.cancel()
            self._clients.discard(client)
            self._stats["clients"] = len(self._clients)
            if self._controller is client:
                self._controller = None
                log.info("control lease released (client disconnected)")
                self._push_status_now()

    async def _greet(self, client: _Client) -> bool:
        """Wait for ``hello``, check the token if the URL lacked it, grant the requested role if free."""
        assert client.ws.request is not None
        token_in_url = "token" in parse_qs(urlsplit(client.ws.request.path).query)
        try:
            hello = parse_client_message(decode_message(await asyncio.wait_for(client.ws.recv(), HELLO_TIMEOUT_S)))
        except (TimeoutError, MessageError, ConnectionClosed):
            hello = None
        if not isinstance(hello, Hello):
            self._count("connections_refused")
            await client.ws.close(CLOSE_POLICY_VIOLATION, "first message must be {type: 'hello', token, role}")
            return False
        if not token_in_url and (
            hello.token is None or not secrets.compare_digest(hello.token.encode(), self.token.encode())
        ):
            self._count("connections_refused")
            await client.ws.close(CLOSE_POLICY_VIOLATION, "token missing or wrong: open the URL the gateway printed")
            return False
        if hello.role == "control" and self._controller is None:
            self._controller, client.role = client, "control"
        self._send(client, {"type": "welcome", "role": client.role})
        self._send(client, self._status_message(client, self._current_status()))
        return True

    def _on_message(self, client: _Client, raw: str | bytes, t_s: float) -> None:
        try:
            data = decode_message(raw)
            if data.get("type") == "frame":
                self._on_frame(client, data, t_s)
                return
            message = parse_client_message(data)
        except MessageError as exc:
            self._reject(client, exc)
            return
        if isinstance(message, Pause):
            self._count("pauses")
            client.paused, client.pending = True, None  # a frame still queued is older than the pause
        elif isinstance(message, TakeControl):
            if self._controller not in (None, client):
                self._reject(client, MessageError("not_controller", "another client holds control; it must leave"))
                return
            self._controller, client.role = client, "control"
            self._push_status_now()
        elif isinstance(message, ReleaseControl) and self._controller is client:
            self._controller, client.role = None, "viewer"
            self._push_status_now()

    def _on_frame(self, client: _Client, data: dict, t_s: float) -> None:
        if client is not self._controller:
            self._count("frames_from_viewers")
            self._reject(client, MessageError("not_controller", "you are a viewer: frames are ignored"), count=False)
            return
        if client.pending is not None:
            self._count("frames_superseded")
        client.pending = (data, t_s)
        client.frame_ready.set()

    async def _process_frames(self, client: _Client) -> None:
        try:
            await self._process_frames_until_closed(client)
        except asyncio.CancelledError:
            raise
        except Exception:  # a bug here must not leave a socket that accepts frames and drops them all
            log.exception("frame processing failed; closing the connection")
            await client.ws.close(1011, "internal error while processing frames")

    async def _process_frames_until_closed(self, client: _Client) -> None:
        while True:
            await client.frame_ready.wait()
            client.frame_ready.clear()
            if client.pending is None or client is not self._controller:
                continue
            data, t_s = client.pending
            client.pending = None
            try:
                message = parse_client_message(data)
            except MessageError as exc:
                self._count("frames_malformed")
                self._reject(client, exc)
                continue
            assert not isinstance(message, Hello | Pause | TakeControl | ReleaseControl)
            if message.visibility != "visible":
                self._count("frames_not_visible")
                continue
            self.slot.put(operator_frame_from_message(message, t_s))
            client.paused = False
            self._count("frames_accepted")

    def _reject(self, client: _Client, error: MessageError, *, count: bool = True) -> None:
        if count:
            self._count("messages_malformed")
        now = time.monotonic()
        client.error_budget = min(
            ERROR_REPLIES_PER_S, client.error_budget + (now - client.error_budget_t) * ERROR_REPLIES_PER_S
        )
        client.error_budget_t = now
        if client.error_budget >= 1.0:
            client.error_budget -= 1.0
            self._send(client, {"type": "error", "code": error.code, "message": str(error)})

    # ---- status back to the page -------------------------------------------------------------------
    async def _push_status(self) -> None:
        period_s = 1.0 / self.config.status_hz
        while True:
            await asyncio.sleep(period_s)
            self._push_status_now()

    def _push_status_now(self) -> None:
        status = self._current_status()
        for client in list(self._clients):
            self._send(client, self._status_message(client, status))

    def _current_status(self) -> HeadsetStatus:
        try:
            return self._status_provider()
        except Exception as exc:  # a broken provider must not kill the gateway; the page shows a hold
            self._status_failures += 1
            if self._status_failures == 1:
                log.exception("status_provider failed; the page shows a hold until it recovers")
            return HeadsetStatus(deadman_held=False, estop_latched=False, hold_reason=f"status unavailable ({exc})")

    def _status_message(self, client: _Client, status: HeadsetStatus) -> dict:
        return {
            "type": "status",
            "role": client.role,
            "controller_present": self._controller is not None,
            "deadman_held": status.deadman_held,
            "estop_latched": status.estop_latched,
            "hold_reason": status.hold_reason,
        }

    def _send(self, client: _Client, message: dict) -> None:
        """Never waits: a client that doesn't read its messages loses them, it can't stall the gateway."""
        transport = client.ws.transport
        if transport is None or transport.get_write_buffer_size() > WRITE_BUFFER_LIMIT_BYTES:
            self._count("sends_skipped")
            return
        broadcast([client.ws], json.dumps(message))

    def _count(self, name: str) -> None:
        self._stats[name] += 1


def _bound_port(server: Server) -> int:
    return int(next(iter(server.sockets)).getsockname()[1])


assert MAX_MESSAGE_BYTES < SOCKET_MAX_BYTES
