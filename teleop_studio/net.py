"""Which host names reach a server of ours: what its URLs may say and what its Origin checks accept."""

from __future__ import annotations

import contextlib
import socket


def reachable_hosts(bind_host: str) -> tuple[str, ...]:
    """Hosts a client can put in the URL: loopback first, then the LAN address and hostname if bound there."""
    if bind_host in ("", "0.0.0.0", "::"):
        return ("127.0.0.1", *_lan_hosts())
    if bind_host == "localhost":
        return ("127.0.0.1",)
    return (f"[{bind_host}]" if ":" in bind_host else bind_host,)


def _lan_hosts() -> list[str]:
    hosts = []
    with contextlib.suppress(OSError), socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.connect(("10.255.255.255", 1))  # UDP connect sends nothing; it only picks the outgoing interface
        hosts.append(probe.getsockname()[0])
    hostname = socket.gethostname()
    if hostname and hostname != "localhost":
        hosts.append(hostname)
    return hosts
