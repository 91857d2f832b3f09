"""Shared fixtures: building a pybullet world costs ~1.5 s, so tests share one per module where they can."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("TELEOP_STUDIO_CACHE", str(Path(__file__).resolve().parent.parent / ".cache"))

REFERENCE_DIR = Path(__file__).resolve().parent.parent.parent / "shared" / "reference"


@pytest.fixture
def reference_dir() -> Path:
    if not REFERENCE_DIR.is_dir():
        pytest.skip(f"reference data not present at {REFERENCE_DIR}")
    return REFERENCE_DIR
