"""Who may move the robot from the console: a per-run token, and one controlling client at a time.

Watching is open to any console client on the allowed origin; anything that moves the robot or clears a
safety state (gizmos, source/retargeter choice, e-stop reset, scene reset) needs the token printed by
``teleop-studio serve``. Pressing the e-stop needs nothing: stopping is always allowed.
"""

from __future__ import annotations

import hmac
import threading

from teleop_studio.errors import TeleopError


class ControlAccess:
    def __init__(self, token: str):
        if len(token) < 16:
            raise TeleopError("the control token must be at least 16 characters; use secrets.token_urlsafe()")
        self._token = token
        self._lock = threading.Lock()
        self._holder: int | None = None

    def try_unlock(self, client_id: int, candidate: str) -> str:
        """Returns a message for that client; on success it becomes the controlling client."""
        if not hmac.compare_digest(candidate.strip().encode(), self._token.encode()):
            return "wrong token: copy it from the terminal that runs `teleop-studio serve`"
        with self._lock:
            if self._holder not in (None, client_id):
                return f"another console (client {self._holder}) holds control; it must release it first"
            self._holder = client_id
        return "you hold control"

    def release(self, client_id: int) -> None:
        with self._lock:
            if self._holder == client_id:
                self._holder = None

    def may_control(self, client_id: int | None) -> bool:
        with self._lock:
            return client_id is not None and client_id == self._holder

    @property
    def holder(self) -> int | None:
        with self._lock:
            return self._holder
