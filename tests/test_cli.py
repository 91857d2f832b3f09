"""The real entry points, run as a user would, for a fraction of the time (style.md habit 11)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

CLI = [sys.executable, "-m", "teleop_studio.cli"]


def _run(args: list[str], timeout_s: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run(CLI + args, capture_output=True, text=True, timeout=timeout_s)


def test_help_lists_the_commands() -> None:
    result = _run(["--help"])
    assert result.returncode == 0
    for command in ("serve", "demo", "bench"):
        assert command in result.stdout


def test_demo_succeeds_and_writes_json(tmp_path: Path) -> None:
    result = _run(["demo", "--out", str(tmp_path / "demo"), "--json", str(tmp_path / "demo.json"), "--no-sensors"])
    assert result.returncode == 0, result.stderr[-2000:]
    assert json.loads((tmp_path / "demo.json").read_text())["success"] is True


def test_serve_starts_prints_the_token_and_stops(tmp_path: Path) -> None:
    result = _run(["serve", "--console-port", "0", "--headset-port", "0", "--no-sensors", "--duration-s", "2"])
    assert result.returncode == 0, result.stderr[-2000:]
    assert "control token" in result.stdout and "headset page: http://127.0.0.1:" in result.stdout
    assert "stopped." in result.stdout


def test_bad_config_is_a_clear_error_not_a_traceback() -> None:
    result = _run(["serve", "--source", "replay", "--no-sensors", "--duration-s", "1"])
    assert result.returncode != 0
    assert "needs --replay FILE" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.slow
def test_bench_sim_quick_writes_the_keys_the_issue_names(tmp_path: Path) -> None:
    out = tmp_path / "sim.json"
    result = _run(["bench", "sim", "--quick", "--json", str(out)], timeout_s=400)
    assert result.returncode == 0, result.stderr[-2000:]
    keys = json.loads(out.read_text())
    for key in (
        "cpu_count", "physics_realtime_factor", "head_camera_hz", "wrist_camera_hz", "all_sensors_head_hz",
        "all_sensors_wrist_hz", "points_per_cloud", "fk_batch1_ms", "fk_batch10000_ms",
    ):  # fmt: skip
        assert key in keys and keys[key] > 0, key


@pytest.mark.slow
def test_bench_loop_quick_writes_the_keys_the_issue_names(tmp_path: Path) -> None:
    out = tmp_path / "loop.json"
    result = _run(["bench", "loop", "--quick", "--json", str(out), "--console-clients", "none"], timeout_s=400)
    assert result.returncode == 0, result.stderr[-2000:]
    keys = json.loads(out.read_text())
    for key in ("loop_hz", "ik_input_to_command_ms_p50", "ik_input_to_command_ms_p99"):
        assert key in keys and keys[key] > 0, key
