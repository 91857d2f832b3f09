"""Fits as picklable tasks, run in a process pool (or in this process for ``--workers 1``).

One task is one training set and one test set: a cross-validation fold, or the final fit on every
cross-validation demonstrator with the held-out trajectory as its test set. The deep network gets a task of
its own per fold (it dominates the run); the cheap scikit-learn models of a fold share one. Each worker is
held to one BLAS/OpenMP thread and one torch thread, so two workers use two cores and every fit computes the
same numbers whatever ``--workers`` is.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from teleop_studio.evaluation._errors import EvaluationError

POLY2_LINEAR = "linear-poly2"  # linear regression on degree-2 polynomial features: the significance test's rival


@dataclass(frozen=True)
class FitTask:
    side: str
    fold: str  # the test demonstrator's name (cross-validation) or FINAL_FOLD
    kinds: tuple[str, ...]
    train_inputs: np.ndarray  # (N_train, 14)
    train_targets_rad: np.ndarray  # (N_train, 7)
    test_inputs: np.ndarray  # (N_test, 14)
    seed: int
    max_epochs: int | None

    @property
    def cost(self) -> float:
        """Rough relative run time, to start the longest tasks first."""
        return len(self.train_inputs) * (100.0 if "deep" in self.kinds else 1.0)


@dataclass(frozen=True)
class FitOutcome:
    side: str
    fold: str
    kind: str
    predictions_rad: np.ndarray  # (N_test, 7)
    n_samples: int
    n_used: int
    fit_s: float
    epochs: int = 0
    converged: bool = True
    final_loss: float = float("nan")
    extra: dict[str, float] = field(default_factory=dict)


FINAL_FOLD = "final"


def _fit_poly2_linear(task: FitTask) -> FitOutcome:
    import time

    from sklearn.linear_model import LinearRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import PolynomialFeatures, StandardScaler

    start = time.perf_counter()
    model = make_pipeline(StandardScaler(), PolynomialFeatures(degree=2), LinearRegression())
    model.fit(task.train_inputs, task.train_targets_rad)
    fit_s = time.perf_counter() - start
    predictions = np.asarray(model.predict(task.test_inputs), dtype=np.float64)  # (N_test, 7)
    n = len(task.train_inputs)
    return FitOutcome(task.side, task.fold, POLY2_LINEAR, predictions, n, n, fit_s)


def _fit_model(task: FitTask, kind: str) -> FitOutcome:
    from teleop_studio.models.correspondence import ArmRegressor, make_regressor
    from teleop_studio.models.correspondence.deep import DeepConfig, DeepRegressor

    if kind == POLY2_LINEAR:
        return _fit_poly2_linear(task)
    model: ArmRegressor
    if kind == "deep":
        config = DeepConfig() if task.max_epochs is None else DeepConfig(max_epochs=task.max_epochs)
        model = DeepRegressor(task.side, task.seed, config=config)
    else:
        model = make_regressor(kind, task.side, seed=task.seed)
    model.fit(task.train_inputs, task.train_targets_rad, progress=False)
    predictions = model.predict_batch(task.test_inputs)  # (N_test, 7)
    info = model.fit_info
    assert info is not None
    return FitOutcome(
        task.side,
        task.fold,
        kind,
        predictions,
        n_samples=info.n_samples,
        n_used=info.n_used,
        fit_s=info.fit_s,
        epochs=info.epochs,
        converged=info.converged,
        final_loss=info.final_loss,
        extra=dict(info.extra),
    )


def run_task(task: FitTask) -> list[FitOutcome]:
    """Fit every kind of ``task`` and predict its test set."""
    return [_fit_model(task, kind) for kind in task.kinds]


_LIMITS: list[Any] = []  # keeps the worker's thread limits alive for the process's lifetime


def _limit_threads() -> None:
    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(1)
    _LIMITS.append(threadpool_limits(limits=1))


@contextmanager
def _one_thread_here() -> Iterator[None]:
    import torch
    from threadpoolctl import threadpool_limits

    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with threadpool_limits(limits=1):
            yield
    finally:
        torch.set_num_threads(previous)


class WorkerPool:
    """``map`` over ``workers`` spawned processes, started on first use and kept for every later map; one
    worker runs everything in this process instead, under the same one-thread limits."""

    def __init__(self, workers: int):
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def map(
        self, fn: Callable[[Any], Any], items: Sequence[Any], on_done: Callable[[Any], None] | None = None
    ) -> list[Any]:
        """``[fn(item) for item in items]``, in order; ``on_done`` sees each result as it finishes."""
        if self.workers == 1:
            return self._map_here(fn, items, on_done)
        if self._pool is None:
            # spawn: a fork would copy the parent's torch and BLAS thread pools (and any lock they hold)
            context = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(self.workers, mp_context=context, initializer=_limit_threads)
        futures = {self._pool.submit(fn, item): i for i, item in enumerate(items)}
        results: list[Any] = [None] * len(items)
        pending: set[Future[Any]] = set(futures)
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    results[futures[future]] = future.result()  # a worker's TeleopError is re-raised here
                    if on_done is not None:
                        on_done(results[futures[future]])
        except BrokenProcessPool as exc:
            raise EvaluationError(
                f"a worker process died ({exc}); it may have run out of memory: retry with --workers 1 "
                f"(this machine has {os.cpu_count()} CPUs)"
            ) from exc
        finally:
            for future in pending:
                future.cancel()
        return results

    @staticmethod
    def _map_here(fn: Callable[[Any], Any], items: Sequence[Any], on_done: Callable[[Any], None] | None) -> list[Any]:
        results = []
        with _one_thread_here():
            for item in items:
                results.append(fn(item))
                if on_done is not None:
                    on_done(results[-1])
        return results
