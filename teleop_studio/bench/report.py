"""Benchmark output: a readable table on stdout and flat, unit-named JSON on disk."""

from __future__ import annotations

import json
import math
import os
import platform
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any


def machine_info() -> dict[str, Any]:
    return {
        "cpu_count": os.cpu_count() or 1,
        "python_version": platform.python_version(),
        "machine": platform.machine(),
    }


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "n/a"
        return f"{value:,.3f}" if abs(value) < 100 else f"{value:,.1f}"
    return str(value)


def print_table(title: str, results: dict[str, Any], note: str = "") -> None:
    width = max(len(k) for k in results)
    print(f"\n{title}")
    print("-" * (width + 20))
    for key, value in results.items():
        print(f"{key:<{width}}  {_fmt(value)}")
    if note:
        print(note)


def write_json(path: str | os.PathLike[str] | None, results: Any) -> None:
    if path is None:
        return
    payload = asdict(results) if is_dataclass(results) and not isinstance(results, type) else dict(results)
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(json.dumps(payload, indent=2, sort_keys=True) + "\n")
    print(f"wrote {target}")
