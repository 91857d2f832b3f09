"""The control loop measured inside the full studio while the console streams to a connected client.

``serve`` runs loop, console, gateway and sensor rig in one process group; this bench swaps the loop's
source for the synthetic 90 Hz operator of ``bench.loop`` and connects one console client:

- ``wire``: a WebSocket client that speaks viser's handshake and drains everything the console sends
  (the cloud, both wrist panes, the robot) without drawing it: the server-side cost of one browser, as when
  the operator's browser or headset runs on another machine;
- ``chromium``: Debian's headless Chromium drawing the console with software WebGL on this same machine
  (the worst case on 2 cores: the browser competes with the simulation for the CPU).
"""

from __future__ import annotations

import asyncio
import multiprocessing as mp
import shutil
import threading
import time
from dataclasses import dataclass
from typing import Any, Literal

import viser

from teleop_studio.bench.loop import produce_synthetic_frames
from teleop_studio.control.timing import latency_stats
from teleop_studio.errors import TeleopError
from teleop_studio.operators.source import SlotSource

ConsoleClient = Literal["none", "wire", "chromium"]


@dataclass(frozen=True)
class ConsoleLoopBench:
    client: str
    loop_hz: float
    input_to_command_ms_p50: float
    input_to_command_ms_p99: float
    console_bytes_per_s: float
    console_cloud_frames_per_s: float
    console_wrist_frames_per_s: float
    head_camera_hz: float
    wrist_camera_hz: float


def _wire_client(port: int, stop: threading.Event, counter: list[int]) -> None:
    """Drain the console in a separate process (a browser is one): in a thread it would share our GIL."""
    ctx = mp.get_context("spawn")
    total, stop_flag = ctx.Value("q", 0), ctx.Event()
    process = ctx.Process(target=_wire_client_process, args=(port, stop_flag, total), daemon=True)
    process.start()
    while not stop.wait(0.1):
        counter[0] = int(total.value)
    stop_flag.set()
    process.join(5.0)
    counter[0] = int(total.value)


def _wire_client_process(port: int, stop: Any, total: Any) -> None:
    import websockets.asyncio.client
    from websockets.typing import Origin, Subprotocol

    async def drain() -> None:
        origin = f"http://127.0.0.1:{port}"
        async with websockets.asyncio.client.connect(
            f"ws://127.0.0.1:{port}",
            origin=Origin(origin),
            subprotocols=[Subprotocol(f"viser-v{viser.__version__}")],
            max_size=None,
        ) as ws:
            while not stop.is_set():
                try:
                    message = await asyncio.wait_for(ws.recv(), timeout=0.2)
                except TimeoutError:
                    continue
                total.value += len(message)

    asyncio.run(drain())


def _chromium_client(port: int, stop: threading.Event, counter: list[int]) -> None:
    from playwright.sync_api import sync_playwright

    executable = shutil.which("chromium")
    if executable is None:
        raise TeleopError("client 'chromium' needs Debian's chromium (apt-get install chromium)")
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=executable,
            headless=True,
            args=["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--enable-unsafe-swiftshader"],
        )
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.on(
            "websocket",
            lambda ws: ws.on("framereceived", lambda payload: counter.__setitem__(0, counter[0] + len(payload))),
        )
        page.goto(f"http://127.0.0.1:{port}")
        while not stop.is_set():
            page.wait_for_timeout(200)
        browser.close()


def bench_console_loop(
    client: ConsoleClient = "wire", duration_s: float = 5.0, warmup_s: float = 3.0
) -> ConsoleLoopBench:
    from teleop_studio.serve import ServeConfig, Studio

    studio = Studio(ServeConfig(source="webxr", retargeter="ik", console_port=0, headset_port=0, sensors=True))
    synthetic = SlotSource("synthetic")
    studio.loop.request_source(synthetic)
    stop = threading.Event()
    received = [0]
    threads = [threading.Thread(target=produce_synthetic_frames, args=(synthetic, 90.0, stop), daemon=True)]
    if client != "none":
        target = _wire_client if client == "wire" else _chromium_client
        threads.append(threading.Thread(target=target, args=(studio.console.port, stop, received), daemon=True))
    try:
        studio.start()
        for t in threads:
            t.start()
        time.sleep(warmup_s)
        rig = studio.rig
        assert rig is not None
        status0, n_lat0, bytes0 = studio.loop.status(), len(studio.loop.latencies_s()), received[0]
        sent0, frames0, t0 = studio.console.frames_sent(), rig.frame_counts(), time.monotonic()
        time.sleep(duration_s)
        elapsed = time.monotonic() - t0
        status1, frames1, sent1 = studio.loop.status(), rig.frame_counts(), studio.console.frames_sent()
        lat = latency_stats(studio.loop.latencies_s()[n_lat0:])
    finally:
        stop.set()
        for t in threads:
            t.join(5.0)
        studio.close()
    assert status0 is not None and status1 is not None and lat is not None
    return ConsoleLoopBench(
        client=client,
        loop_hz=(status1.tick - status0.tick) / elapsed,
        input_to_command_ms_p50=lat.median_ms,
        input_to_command_ms_p99=lat.p99_ms,
        console_bytes_per_s=(received[0] - bytes0) / elapsed,
        console_cloud_frames_per_s=(sent1["cloud"] - sent0["cloud"]) / elapsed,
        console_wrist_frames_per_s=(sent1["wrist"] - sent0["wrist"]) / elapsed,
        head_camera_hz=(frames1[0] - frames0[0]) / elapsed,
        wrist_camera_hz=(frames1[1] - frames0[1]) / elapsed,
    )
