"""Build the default correspondence models shipped in teleop_studio/models/defaults/ (deterministic).

    .venv/bin/python scripts/build_default_models.py            # linear + deep, both arms (~4 min on 2 cores)
    .venv/bin/python scripts/build_default_models.py --kinds svr-rbf --out DIR

The models are fitted on the default SYNTHETIC dataset (seed 0, 11 demonstrators); the deep network trains
single-threaded with a fixed seed, so the same code gives the same weights.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from teleop_studio.models.correspondence.defaults import SHIPPED_KINDS, build_models
from teleop_studio.models.correspondence.regressor import load_regressor
from teleop_studio.models.correspondence.zoo import DEFAULT_MODEL_DIR


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--kinds", default=",".join(SHIPPED_KINDS), help="comma-separated model kinds")
    parser.add_argument("--out", type=Path, default=DEFAULT_MODEL_DIR)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    paths = build_models(tuple(args.kinds.split(",")), args.out, progress=True)
    for path in paths:
        info = load_regressor(path).fit_info
        assert info is not None
        print(
            f"{path}: {path.stat().st_size / 1e3:.0f} kB, {info.n_used} samples, fit {info.fit_s:.1f} s, "
            f"epochs {info.epochs}, converged {info.converged}"
        )
    print(f"built {len(paths)} models in {time.perf_counter() - start:.0f} s (data: SYNTHETIC, seed 0)")


if __name__ == "__main__":
    main()
