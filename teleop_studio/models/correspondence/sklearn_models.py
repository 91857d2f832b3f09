"""The seed's baselines with scikit-learn: linear regression, kernel ridge (poly-2, RBF), SVR (poly-2, poly-3, RBF).

Settings are scikit-learn's defaults except where a default is unusable here, and each exception is stated:

- polynomial kernels use ``coef0=1`` (the default 0 gives a homogeneous polynomial with no linear terms);
- SVR fits standardized targets (one SVR per joint through ``MultiOutputRegressor``), so the default
  ``epsilon=0.1`` tube means 0.1 standard deviations of each joint rather than 0.1 rad for every joint;
- kernel models train on a seeded random subsample of ``max_train_samples`` rows (3,000 by default). Kernel
  ridge needs the full N x N Gram matrix (36k samples -> 10 GB) and SVR is O(N^2)-O(N^3) per joint, so the
  full ~40k rows are out of reach on a 2-core machine; tables state the subsample.

Files are joblib pickles (scikit-learn's documented persistence): load only files you made or trust.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import joblib
import numpy as np
import sklearn
from sklearn.kernel_ridge import KernelRidge
from sklearn.linear_model import LinearRegression
from sklearn.multioutput import MultiOutputRegressor
from sklearn.svm import SVR

from teleop_studio.models.correspondence.regressor import (
    N_JOINTS,
    ArmRegressor,
    FitInfo,
    ModelError,
    Standardizer,
)

FILE_FORMAT = 1
DEFAULT_MAX_TRAIN_SAMPLES = 3000


def _estimator(kind: str) -> Any:
    if kind == "linear":
        return LinearRegression()
    if kind == "krr-poly2":
        return KernelRidge(kernel="poly", degree=2, coef0=1.0)
    if kind == "krr-rbf":
        return KernelRidge(kernel="rbf")
    if kind == "svr-poly2":
        return MultiOutputRegressor(SVR(kernel="poly", degree=2, coef0=1.0))
    if kind == "svr-poly3":
        return MultiOutputRegressor(SVR(kernel="poly", degree=3, coef0=1.0))
    if kind == "svr-rbf":
        return MultiOutputRegressor(SVR(kernel="rbf"))
    raise ModelError(f"unknown scikit-learn model {kind!r}; choose one of {sorted(SKLEARN_LABELS)}")


SKLEARN_LABELS: dict[str, str] = {
    "linear": "Linear Regression",
    "krr-poly2": "Kernel Regression (Poly=2)",
    "krr-rbf": "Kernel Regression (RBF)",
    "svr-poly2": "SVR (Poly=2)",
    "svr-poly3": "SVR (Poly=3)",
    "svr-rbf": "SVR (RBF)",
}


class SklearnRegressor(ArmRegressor):
    """One scikit-learn estimator behind the ArmRegressor interface; ``kind`` picks it."""

    kind: ClassVar[str] = "sklearn"  # replaced per instance
    label: ClassVar[str] = "scikit-learn"

    def __init__(self, kind: str, side: str, seed: int = 0, max_train_samples: int = DEFAULT_MAX_TRAIN_SAMPLES):
        super().__init__(side, seed)
        self.estimator = _estimator(kind)
        self.kind = kind  # type: ignore[misc]  # per-instance: one class serves six kinds
        self.label = SKLEARN_LABELS[kind]  # type: ignore[misc]
        if max_train_samples < 50:
            raise ModelError(f"max_train_samples={max_train_samples}: use at least 50")
        self.max_train_samples = max_train_samples
        self.y_std: Standardizer | None = None
        self.is_kernel = kind != "linear"

    def _fit(self, x_std: np.ndarray, targets_rad: np.ndarray, progress: bool) -> FitInfo:
        rows = np.arange(len(x_std))
        if self.is_kernel and len(rows) > self.max_train_samples:
            rows = np.sort(np.random.default_rng(self.seed).choice(rows, self.max_train_samples, replace=False))
        self.y_std = Standardizer.fit(targets_rad[rows])
        self.estimator.fit(x_std[rows], self.y_std.forward(targets_rad[rows]))
        return FitInfo(n_samples=len(x_std), n_used=len(rows), fit_s=0.0)

    def _y(self) -> Standardizer:
        assert self.y_std is not None
        return self.y_std

    def _predict_one(self, x_std: np.ndarray) -> np.ndarray:
        return self._predict_batch(x_std[None, :])[0]

    def _predict_batch(self, x_std: np.ndarray) -> np.ndarray:
        y = np.asarray(self.estimator.predict(x_std), dtype=np.float64).reshape(len(x_std), N_JOINTS)
        return self._y().inverse(y)

    def _save(self, path: Path) -> None:
        assert self.x_std is not None and self.fit_info is not None
        payload = {
            "format": FILE_FORMAT,
            "sklearn_version": sklearn.__version__,
            "kind": self.kind,
            "side": self.side,
            "seed": self.seed,
            "max_train_samples": self.max_train_samples,
            "x_std": self.x_std.to_dict(),
            "y_std": self._y().to_dict(),
            "fit_info": self.fit_info,
            "estimator": self.estimator,
        }
        joblib.dump(payload, path, compress=3)

    @classmethod
    def load(cls, path: Path) -> SklearnRegressor:
        try:
            payload = joblib.load(path)
        except Exception as exc:  # a truncated or foreign pickle raises anything
            raise ModelError(f"{path}: not a readable model file ({type(exc).__name__}: {exc})") from exc
        if not isinstance(payload, dict) or payload.get("format") != FILE_FORMAT:
            raise ModelError(f"{path}: not a Teleop Studio scikit-learn model (format {FILE_FORMAT})")
        if payload.get("sklearn_version") != sklearn.__version__:  # pickles are only promised within a version
            raise ModelError(
                f"{path} was saved with scikit-learn {payload.get('sklearn_version')}, this is {sklearn.__version__}; "
                "refit it (`python scripts/build_default_models.py`, or delete the cache copy to rebuild it)"
            )
        model = cls(payload["kind"], payload["side"], payload["seed"], payload["max_train_samples"])
        model.estimator = payload["estimator"]
        model.x_std = Standardizer.from_dict(payload["x_std"])
        model.y_std = Standardizer.from_dict(payload["y_std"])
        model.fit_info = payload["fit_info"]
        return model
