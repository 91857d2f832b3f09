"""Every numbered example runs, and the package and examples pass ruff and mypy (style.md: gates from day one)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "examples").glob("[0-9][0-9]_*.py"))
TINY_ARGS = {"00_headless_world.py": ["--seconds", "0.2"], "02_gizmo_teleop_headless.py": ["--seconds", "0.5"]}


@pytest.mark.slow
@pytest.mark.parametrize("example", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(example: Path) -> None:
    result = subprocess.run(
        [sys.executable, str(example), *TINY_ARGS.get(example.name, [])],
        capture_output=True, text=True, timeout=180, cwd=ROOT,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip(), "an example should say what it showed"


@pytest.mark.slow
@pytest.mark.parametrize(
    "tool",
    [
        [sys.executable, "-m", "ruff", "check", "teleop_studio", "tests", "examples"],
        [sys.executable, "-m", "ruff", "format", "--check", "teleop_studio", "tests", "examples"],
        [sys.executable, "-m", "mypy", "teleop_studio", "examples"],
    ],
    ids=["ruff-check", "ruff-format", "mypy"],
)
def test_quality_gate(tool: list[str]) -> None:
    result = subprocess.run(tool, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0, (result.stdout + result.stderr)[-3000:]
