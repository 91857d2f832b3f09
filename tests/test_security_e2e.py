"""Hostile input through the real gateway into the running control loop: nothing out of limits reaches the robot.

The studio runs for real (gateway thread, control loop thread, pybullet); a wrapper around the world's
``command`` records every joint target the robot receives while a client sends garbage, NaN, huge numbers,
wild jumps and a 10,000-frame burst, interleaved with valid frames that keep the deadman held.
"""

from __future__ import annotations

import json
import os
import random
import time

import numpy as np
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect
from websockets.typing import Origin

from teleop_studio.serve import ServeConfig, Studio
from teleop_studio.types import ArmCommand


@pytest.fixture
def studio():
    s = Studio(ServeConfig(source="webxr", retargeter="ik", console_port=0, headset_port=0, sensors=False))
    received: list[ArmCommand] = []
    real_command = s.world.command

    def recording_command(cmd: ArmCommand) -> None:
        received.append(cmd)
        real_command(cmd)

    s.world.command = recording_command  # type: ignore[method-assign]
    s.received = received  # type: ignore[attr-defined]
    s.start()
    yield s
    s.close()


def _frame(seq: int, p: list[float], squeeze: float = 1.0) -> dict:
    grip = {"p": p, "q": [0.0, 0.0, 0.0, 1.0]}
    buttons = [{"pressed": False, "value": 0.0}, {"pressed": True, "value": squeeze}]
    return {
        "type": "frame", "seq": seq, "t_ms": float(seq), "visibility": "visible",
        "head": {"p": [0.0, 1.6, 0.0], "q": [0.0, 0.0, 0.0, 1.0]},
        "left": None, "right": {"grip": grip, "buttons": buttons, "axes": [], "hand": None},
    }  # fmt: skip


def test_foreign_origin_and_missing_token_cannot_connect(studio: Studio) -> None:
    with pytest.raises(InvalidStatus):
        connect(studio.gateway.ws_url, origin=Origin("https://evil.example"), open_timeout=3)
    origin = Origin(f"http://127.0.0.1:{studio.gateway.port}")
    bare_url = studio.gateway.ws_url.split("?")[0]
    with connect(bare_url, origin=origin, open_timeout=3) as ws:  # no token in the URL, wrong one in hello
        ws.send(json.dumps({"type": "hello", "token": "not-the-token", "role": "control"}))
        with pytest.raises(Exception):  # noqa: B017 - the gateway closes the socket (1008)
            for _ in range(20):
                ws.recv(timeout=2)
    assert studio.gateway.stats().frames_accepted == 0


def test_garbage_never_moves_the_robot_out_of_limits(studio: Studio) -> None:
    rng = random.Random(7)
    origin = Origin(f"http://127.0.0.1:{studio.gateway.port}")
    hostile: list[str | bytes] = [
        os.urandom(64),
        "not json",
        "NaN",
        json.dumps({"type": "frame"}),
        '{"type": "frame", "seq": 1, "head": {"p": [NaN, 0, 0], "q": [0, 0, 0, 1]}}',
        json.dumps(_frame(5, [1e308, 1e308, 1e308])),
        json.dumps(_frame(6, [0.2, 1.2])),  # wrong shape
        json.dumps({**_frame(7, [0.2, 1.2, -0.3]), "right": {"grip": {"p": [0, 0, 0], "q": [0, 0, 0, 5]}}}),
        "[" * 10_000,
    ]
    with connect(studio.gateway.ws_url, origin=origin, open_timeout=5, max_queue=None) as ws:
        ws.send(json.dumps({"type": "hello", "token": studio.gateway.token, "role": "control"}))
        seq, p = 100, np.array([0.2, 1.2, -0.3])
        for round_ in range(40):
            p = p + np.array([rng.uniform(-0.01, 0.01) for _ in range(3)])
            ws.send(json.dumps(_frame(seq, p.tolist())))
            seq += 1
            ws.send(rng.choice(hostile))
            if round_ % 10 == 0:  # a wild jump: the gate must reject it, not follow it
                ws.send(json.dumps(_frame(seq, (p + [2.0, 0, 0]).tolist())))
                seq += 1
            time.sleep(0.01)
        for i in range(10_000):  # a burst of valid-looking frames walking far away
            ws.send(json.dumps(_frame(seq + i, (p + [0.0, 0.0, -0.0002 * i]).tolist())))
        time.sleep(1.0)
        ws.send(json.dumps({"type": "frame", "seq": -1}))
    time.sleep(0.5)
    assert studio.loop.status().tick > 50, "the control loop stopped running"
    stats = studio.gateway.stats()
    assert stats.messages_malformed > 0 and stats.frames_accepted > 0
    arms = {side: studio.world.description.arm(side) for side in ("left", "right")}
    assert studio.received, "the robot received no commands at all"
    for cmd in studio.received:  # type: ignore[attr-defined]
        q = cmd.q_target_rad
        assert np.isfinite(q).all()
        assert np.all(q >= arms[cmd.side].lower_rad - 1e-9) and np.all(q <= arms[cmd.side].upper_rad + 1e-9)
