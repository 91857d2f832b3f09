"""Per-frame latency and batch throughput of every retargeter, single-threaded.

Frames come from a short synthetic demonstrator session (seeded), replayed as operator frames with the
deadman held, so each retargeter does its real per-frame work: features + model for the learned maps, the
clutch + DLS IK for ``ik``. Latency is timed around ``Retargeter.retarget`` (what the control loop calls);
throughput around ``ArmRegressor.predict_batch`` on 10,000 rows. The deep network is timed twice: the
numpy path the loop uses and the torch module itself, to show what the fused path saves.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch

from teleop_studio.models.correspondence.deep import DeepRegressor
from teleop_studio.models.correspondence.features import features_from_poses
from teleop_studio.models.correspondence.retargeter import CorrespondenceRetargeter
from teleop_studio.models.registry import RETARGETERS, make_retargeter
from teleop_studio.robot.description import load_baxter
from teleop_studio.robot.kinematics import arm_kinematics
from teleop_studio.types import ArmState, OperatorFrame

BATCH_ROWS = 10_000


def _frames(n: int, seed: int) -> tuple[list[OperatorFrame], np.ndarray]:
    from teleop_studio.data.synthetic_correspondence import generate_correspondence

    data = generate_correspondence(
        n_demonstrators=1, seed=seed, right_duration_s=(30.0, 30.0), left_duration_s=(5.0, 5.0)
    )
    s = data.demonstrators[0].sessions["right"]
    frames = [s.operator_frame(i, squeeze=(1.0, 1.0)) for i in range(min(n, len(s.t_s)))]
    return frames, features_from_poses(s.headset, s.left_controller, s.right_controller)


def _percentiles_ms(durations_s: list[float]) -> tuple[float, float]:
    d = np.asarray(durations_s) * 1e3
    return float(np.median(d)), float(np.percentile(d, 99))


def bench_retarget(n_frames: int = 1000, names: tuple[str, ...] | None = None, seed: int = 0) -> dict[str, Any]:
    """Flat results: ``<name>_frame_median_ms``, ``<name>_frame_p99_ms``, ``<name>_batch_frames_per_s``."""
    from threadpoolctl import threadpool_limits

    previous_threads = torch.get_num_threads()
    torch.set_num_threads(1)  # "on one core": torch, and numpy's BLAS / OpenMP through threadpoolctl
    try:
        with threadpool_limits(limits=1):
            return _bench(n_frames, names or tuple(RETARGETERS), seed)
    finally:
        torch.set_num_threads(previous_threads)


def _bench(n_frames: int, names: tuple[str, ...], seed: int) -> dict[str, Any]:
    frames, features = _frames(n_frames, seed)
    spec = load_baxter().arm("right")
    q0 = spec.neutral_rad
    T0 = arm_kinematics("right").forward(q0[None])[0]
    arm = ArmState(q0, np.zeros(7), T0, 0.02, False, None)
    rows = features[np.arange(BATCH_ROWS) % len(features)]
    results: dict[str, Any] = {"frames_timed": len(frames), "torch_threads": 1}
    for name in names:
        retargeter = make_retargeter(name)
        for frame in frames[:50]:  # warm caches and the IK clutch
            retargeter.retarget(frame, "right", arm)
        times = []
        for frame in frames:
            t0 = time.perf_counter()
            retargeter.retarget(frame, "right", arm)
            times.append(time.perf_counter() - t0)
        results[f"{name}_frame_median_ms"], results[f"{name}_frame_p99_ms"] = _percentiles_ms(times)
        if isinstance(retargeter, CorrespondenceRetargeter):
            model = retargeter.models["right"]
            t0 = time.perf_counter()
            model.predict_batch(rows)
            results[f"{name}_batch_frames_per_s"] = BATCH_ROWS / (time.perf_counter() - t0)
            if isinstance(model, DeepRegressor):
                results.update(_deep_paths(model, features[: len(frames)]))
    return results


def _deep_paths(model: DeepRegressor, features: np.ndarray) -> dict[str, float]:
    """The model alone, one frame at a time: the numpy path vs the torch module."""
    numpy_s, torch_s = [], []
    for x in features:
        t0 = time.perf_counter()
        model.predict(x)
        numpy_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        model.torch_predict_batch(x[None])
        torch_s.append(time.perf_counter() - t0)
    numpy_median, numpy_p99 = _percentiles_ms(numpy_s)
    torch_median, torch_p99 = _percentiles_ms(torch_s)
    return {
        "deep_model_frame_median_ms": numpy_median,
        "deep_model_frame_p99_ms": numpy_p99,
        "deep_torch_frame_median_ms": torch_median,
        "deep_torch_frame_p99_ms": torch_p99,
        "deep_fused_speedup": torch_median / numpy_median,
    }
