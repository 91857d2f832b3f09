"""Sensor throughput and fidelity numbers for ``bench sim``; free of physics (snapshots come in a list).

Alone rates time back-to-back synchronous renders (including the point cloud and the copy out of shared
memory). All-together rates stream with a 240 Hz publisher thread running, with both targets scaled up
by the same factor and no frame dropping, so the worker is saturated and the two streams share it in the
30:25 ratio of the real targets: a result at or above 30 / 25 Hz means the real targets have headroom.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from teleop_studio.sensors._fidelity import compare_depth, exact_robot_depth
from teleop_studio.sensors._rig import SensorRig, SensorRigConfig
from teleop_studio.types import ObjectSpec, SensorSnapshot

_SATURATE = 4.0  # target rates x this while measuring capacity


@dataclass(frozen=True)
class SensorBenchResult:
    """Medians over the run; rates in Hz, per camera."""

    backend: str
    mesh_ratio: float
    wrist_mesh_ratio: float
    head_camera_hz: float  # 640x480 depth + noise + cloud, head alone
    wrist_camera_hz: float  # each wrist camera, both wrists rendered, head off
    all_sensors_head_hz: float  # head while the wrists also stream and snapshots arrive at 240 Hz
    all_sensors_wrist_hz: float
    points_per_cloud: int
    depth_error_robot_mm: float  # mean |z| error on robot pixels vs full meshes, before Kinect noise
    stage_ms: dict[str, float]  # median worker time per stage while streaming


def bench_sensors(
    objects: Sequence[ObjectSpec],
    snapshots: Sequence[SensorSnapshot],
    duration_s: float = 3.0,
    config: SensorRigConfig | None = None,
    publish_hz: float = 240.0,
) -> SensorBenchResult:
    """Measure the rig on ``snapshots`` (cycled; give a few hundred of a moving robot for realism)."""
    assert snapshots, "need at least one snapshot"
    config = config or SensorRigConfig()
    with SensorRig(objects, config) as rig:
        head_hz, points = _alone_rate(rig, snapshots, duration_s, head=True)
        wrist_hz, _ = _alone_rate(rig, snapshots, duration_s, head=False)
        all_head, all_wrist, stages = _streaming_rates(rig, snapshots, duration_s, publish_hz)
        depth = rig.clean_head_depth(snapshots[0], robot_only=True)
        backend = rig.backend or config.backend
    fidelity = compare_depth(depth, exact_robot_depth(snapshots[0]))
    return SensorBenchResult(
        backend,
        config.mesh_ratio,
        config.wrist_mesh_ratio,
        head_hz,
        wrist_hz,
        all_head,
        all_wrist,
        points,
        fidelity.mean_abs_error_mm,
        stages,
    )


def _alone_rate(
    rig: SensorRig, snapshots: Sequence[SensorSnapshot], duration_s: float, head: bool
) -> tuple[float, int]:
    periods: list[float] = []
    points: list[int] = []
    rig.render(snapshots[0], head=head, wrists=not head)  # warm-up: first frames allocate GL targets
    end, i = time.monotonic() + duration_s, 0
    while time.monotonic() < end or len(periods) < 5:
        t0 = time.perf_counter()
        frame = rig.render(snapshots[i % len(snapshots)], head=head, wrists=not head)
        periods.append(time.perf_counter() - t0)
        if frame.head_cloud is not None:
            points.append(len(frame.head_cloud.points_base_m))
        i += 1
    return 1.0 / float(np.median(periods)), int(np.median(points)) if points else 0


def _streaming_rates(
    rig: SensorRig, snapshots: Sequence[SensorSnapshot], duration_s: float, publish_hz: float
) -> tuple[float, float, dict[str, float]]:
    stop = threading.Event()

    def publish() -> None:
        period, next_t, i = 1.0 / publish_hz, time.monotonic(), 0
        while not stop.is_set():
            rig.publish(snapshots[i % len(snapshots)])
            i += 1
            next_t += period
            time.sleep(max(0.0, next_t - time.monotonic()))

    publisher = threading.Thread(target=publish, name="bench-publisher", daemon=True)
    publisher.start()
    try:
        rig.start_streaming(rig.config.head_hz * _SATURATE, rig.config.wrist_hz * _SATURATE, drop_late=False)
        time.sleep(0.3)
        samples: list[tuple[float, int, int]] = []
        stages: list[dict[str, float]] = []
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            samples.append((time.monotonic(), *rig.frame_counts()))
            frame = rig.latest_frame()  # a consumer copies frames out, as the console would
            if frame is not None:
                stages.append(frame.render_ms)
            time.sleep(1.0 / 30.0)
        rig.stop_streaming()
    finally:
        stop.set()
        publisher.join(timeout=2.0)
    head_hz, wrist_hz = _median_window_rates(np.array(samples))
    keys = stages[-1].keys() if stages else ()
    return head_hz, wrist_hz, {k: float(np.median([s[k] for s in stages if k in s])) for k in keys}


def _median_window_rates(samples: np.ndarray, window_s: float = 0.5) -> tuple[float, float]:
    """Median over ~0.5 s windows of (frames / seconds) for the head and wrist counters."""
    t = samples[:, 0]
    rates = []
    start = 0
    for j in range(len(t)):
        if t[j] - t[start] >= window_s:
            dt = t[j] - t[start]
            rates.append(((samples[j, 1] - samples[start, 1]) / dt, (samples[j, 2] - samples[start, 2]) / dt))
            start = j
    if not rates:
        dt = max(t[-1] - t[0], 1e-9)
        rates.append(((samples[-1, 1] - samples[0, 1]) / dt, (samples[-1, 2] - samples[0, 2]) / dt))
    r = np.array(rates)
    return float(np.median(r[:, 0])), float(np.median(r[:, 1]))
