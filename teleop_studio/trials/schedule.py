"""Which trials, in which order, and who runs them: the seed's randomized sessions on an existing engine.

The seed's protocol: each operator does every model five times, in a randomized order. Here each
operator's session is the shuffled list of (retargeter, repetition) pairs (seeded), and repetition k of an
operator has the same seed -- box placement and the operator's noise -- for every retargeter (a paired
design: differences between models are not differences in luck). The simulated operators do not learn
across trials, so the order is recorded (``order_index``) but cannot change a result.

Trials are independent, so they run on the standard library's process pool (spawned workers; pybullet is
per process) or as Ray tasks (``--executor ray``); there is no scheduler of our own.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Literal

import numpy as np

from teleop_studio.trials.runner import TrialRun, TrialSpec, run_trial
from teleop_studio.trials.simulated_operator import OperatorProfile
from teleop_studio.trials.trial import TrialError

ExecutorKind = Literal["process", "ray"]
EXECUTORS: tuple[ExecutorKind, ...] = ("process", "ray")
# One thread per trial worker: torch and BLAS would otherwise each start a thread per core in every worker.
_SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def plan_trials(
    retargeters: Sequence[str],
    operators: Sequence[OperatorProfile],
    trials: int,
    *,
    seed: int = 0,
    time_limit_s: float = 60.0,
    record_dir: Path | None = None,
) -> list[TrialSpec]:
    """Every (operator, retargeter, repetition), each operator's session shuffled; sorted by session order."""
    if trials < 1:
        raise TrialError(f"trials={trials!r}: ask for at least 1 trial per retargeter and operator")
    if not retargeters:
        raise TrialError("no retargeters given: name at least one, e.g. --retargeters ik,trainer,constant")
    specs = []
    for op in operators:
        session = [(name, k) for name in retargeters for k in range(trials)]
        order = np.random.default_rng([seed, op.index, 0x0DE]).permutation(len(session))
        for position, index in enumerate(order):
            name, k = session[int(index)]
            record = None
            if record_dir is not None:
                record = record_dir / f"{op.name}_{position:03d}_{name}_trial{k}.mcap"
            specs.append(
                TrialSpec(
                    retargeter=name,
                    operator=op,
                    trial_index=k,
                    seed=int(np.random.default_rng([seed, op.index, k]).integers(2**31)),
                    order_index=position,
                    time_limit_s=time_limit_s,
                    record_path=record,
                )
            )
    return sorted(specs, key=lambda s: (s.order_index, s.operator.index))


def run_trials(
    specs: Sequence[TrialSpec],
    executor: ExecutorKind = "process",
    workers: int | None = None,
    on_done: Callable[[TrialRun], None] | None = None,
) -> list[TrialRun]:
    """Run every spec on ``executor`` with ``workers`` processes; results in ``specs`` order."""
    if executor not in EXECUTORS:
        raise TrialError(f"unknown executor {executor!r}; choose one of {list(EXECUTORS)}")
    n = max(1, min(workers or os.cpu_count() or 1, len(specs)))
    runner = _run_ray if executor == "ray" else _run_processes
    by_id: dict[int, TrialRun] = {}
    for index, run in runner(list(specs), n):
        by_id[index] = run
        if on_done is not None:
            on_done(run)
    return [by_id[i] for i in range(len(specs))]


def _run_processes(specs: list[TrialSpec], workers: int) -> Iterator[tuple[int, TrialRun]]:
    if workers == 1:  # no pool for one worker: same code path, easier to debug and profile
        for i, spec in enumerate(specs):
            yield i, run_trial(spec)
        return
    previous = {k: os.environ.get(k) for k in _SINGLE_THREAD_ENV}
    os.environ.update(_SINGLE_THREAD_ENV)  # inherited by the spawned workers
    try:
        context = multiprocessing.get_context("spawn")  # a fresh interpreter: no inherited pybullet or torch
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(run_trial, spec): i for i, spec in enumerate(specs)}
            for future in as_completed(futures):
                yield futures[future], future.result()
    finally:
        for key, value in previous.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _run_ray(specs: list[TrialSpec], workers: int) -> Iterator[tuple[int, TrialRun]]:
    try:
        import ray
    except ImportError as exc:
        raise TrialError(
            "--executor ray needs Ray: install the optional extra (pip install 'teleop-studio[ray]') "
            "or use --executor process"
        ) from exc
    started_here = not ray.is_initialized()
    if started_here:  # a local instance; to use a cluster, ray.init(address=...) before calling this
        ray.init(num_cpus=workers, include_dashboard=False, runtime_env={"env_vars": dict(_SINGLE_THREAD_ENV)})
    try:
        remote = ray.remote(num_cpus=1)(run_trial)
        pending = {remote.remote(spec): i for i, spec in enumerate(specs)}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                yield pending.pop(ref), ray.get(ref)
    finally:
        if started_here:
            ray.shutdown()
