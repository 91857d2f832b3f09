"""The default correspondence models: fitted on the default synthetic dataset (seed 0, 11 demonstrators).

The deep network and linear regression for each arm ship with the package (``models/defaults/``, ~0.2 MB,
made by ``scripts/build_default_models.py``). The kernel models would be megabytes each (they keep their
training rows), so they are fitted on first use into the cache directory from the same seeded data, under a
file lock so parallel trial workers build once. Same seed, same thread count -> the same files.
"""

from __future__ import annotations

import fcntl
import functools
import logging
import os
from pathlib import Path

import numpy as np

from teleop_studio.models.correspondence.regressor import ArmRegressor, load_regressor, model_filename
from teleop_studio.models.correspondence.zoo import DEFAULT_MODEL_DIR, MODEL_KINDS, make_regressor

SHIPPED_KINDS: tuple[str, ...] = ("linear", "deep")
DEFAULT_DATA_SEED = 0
DEFAULT_DEMONSTRATORS = 11
SIDES = ("right", "left")
_CODE_VERSION = "2026-12-12 trainer gripper down"  # bump when the generator's or trainer's code changes
_log = logging.getLogger(__name__)


def built_model_dir() -> Path:
    """Named by what the models depend on (generator settings, features, scikit-learn), so a change rebuilds."""
    import hashlib

    import sklearn

    from teleop_studio.data.synthetic_correspondence import GeneratorParams
    from teleop_studio.models.correspondence.features import FEATURE_NAMES
    from teleop_studio.robot.description import cache_dir

    params = GeneratorParams(n_demonstrators=DEFAULT_DEMONSTRATORS, seed=DEFAULT_DATA_SEED)
    key = f"{params.to_json()}|{FEATURE_NAMES}|canonical-w>=0|sklearn {sklearn.__version__}|{_CODE_VERSION}"
    digest = hashlib.sha256(key.encode()).hexdigest()[:12]
    return cache_dir() / "models" / f"synthetic-seed{DEFAULT_DATA_SEED}-n{DEFAULT_DEMONSTRATORS}-{digest}"


@functools.cache
def _default_training_rows(side: str) -> tuple[np.ndarray, np.ndarray]:
    """Every default demonstrator's (inputs, targets) for ``side``; generated once per process (~20 s)."""
    from teleop_studio.data.dataset import from_generated
    from teleop_studio.data.synthetic_correspondence import generate_correspondence

    data = generate_correspondence(n_demonstrators=DEFAULT_DEMONSTRATORS, seed=DEFAULT_DATA_SEED)
    demonstrators = from_generated(data, side)
    return np.concatenate([d.inputs for d in demonstrators]), np.concatenate([d.targets_rad for d in demonstrators])


def fit_default(kind: str, side: str, progress: bool = False) -> ArmRegressor:
    """``kind`` fitted on every default synthetic demonstrator's ``side``-arm session (deterministic)."""
    inputs, targets = _default_training_rows(side)
    return make_regressor(kind, side, seed=DEFAULT_DATA_SEED).fit(inputs, targets, progress=progress)


def build_models(kinds: tuple[str, ...], out_dir: Path, progress: bool = False) -> list[Path]:
    """Fit and save ``kinds`` for both arms into ``out_dir``; returns the files written."""
    paths = []
    for kind in kinds:
        for side in SIDES:
            path = out_dir / model_filename(kind, side)
            tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")
            fit_default(kind, side, progress).save(tmp)
            os.replace(tmp, path)  # atomic: a reader sees the old file or the whole new one
            paths.append(path)
    return paths


def default_model_file(kind: str, side: str) -> Path:
    """The default model file for ``kind``/``side``: shipped, or built once into the cache."""
    if kind not in MODEL_KINDS:
        from teleop_studio.models.correspondence.regressor import ModelError

        raise ModelError(f"unknown correspondence model {kind!r}; choose one of {list(MODEL_KINDS)}")
    shipped = DEFAULT_MODEL_DIR / model_filename(kind, side)
    if shipped.is_file():
        return shipped
    out_dir = built_model_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / model_filename(kind, side)
    with open(out_dir / ".build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # parallel workers wait for the first builder
        if not path.is_file():
            _log.warning("fitting the default %s models on synthetic data into %s (once, ~30 s)", kind, out_dir)
            build_models((kind,), out_dir)
    return path


def load_default(kind: str, side: str) -> ArmRegressor:
    return load_regressor(default_model_file(kind, side))
