"""``teleop-studio``: the command line. Configs are frozen dataclasses; tyro turns them into subcommands."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import tyro

from teleop_studio.errors import TeleopError


@dataclass(frozen=True)
class DemoCommand:
    """Headless demo: scripted pick-and-place in pybullet, scored, with sensor images written to --out."""

    out: Path = Path("out/demo")
    json: Path | None = None
    sensors: bool = True


@dataclass(frozen=True)
class BenchSimCommand:
    """Physics, kinematics and sensor speed on this machine (medians over repeats)."""

    json: Path | None = None
    repeats: int = 5
    seconds_per_sensor_run: float = 4.0
    backend: Literal["auto", "egl", "pybullet"] = "auto"
    quick: bool = False  # tiny durations, for smoke tests


@dataclass(frozen=True)
class BenchLoopCommand:
    """Control-loop rate and input-to-command latency per retargeter, alone and inside `serve` with a client."""

    json: Path | None = None
    retargeters: tuple[str, ...] = ("ik",)
    duration_s: float = 5.0
    console_clients: tuple[Literal["none", "wire", "chromium"], ...] = ("wire",)
    quick: bool = False


from teleop_studio.serve import ServeConfig  # noqa: E402  (a config dataclass; cheap to import)


@dataclass(frozen=True)
class BenchHelp:
    """Benchmarks: `teleop-studio bench {sim,loop} --json FILE`."""


COMMANDS: dict[str, Callable[..., object]] = {"serve": ServeConfig, "demo": DemoCommand, "bench": BenchHelp}
BENCHES: dict[str, Callable[..., object]] = {"sim": BenchSimCommand, "loop": BenchLoopCommand}


def run(cmd: object) -> None:
    if isinstance(cmd, ServeConfig):
        from teleop_studio.serve import serve

        serve(cmd)
    elif isinstance(cmd, DemoCommand):
        from teleop_studio.demo import main_demo

        if not main_demo(cmd.out, cmd.json, cmd.sensors).success:
            raise SystemExit(1)
    elif isinstance(cmd, BenchSimCommand):
        from teleop_studio.bench.sim import main_bench_sim

        main_bench_sim(cmd)
    elif isinstance(cmd, BenchLoopCommand):
        from teleop_studio.bench.loop_cli import main_bench_loop

        main_bench_loop(cmd)
    else:  # pragma: no cover - only the registered types reach here
        raise TeleopError(f"unknown command {cmd!r}; choose one of {sorted(COMMANDS)}")


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else list(argv)
    try:  # configs validate themselves while tyro builds them, so parsing can raise our errors too
        if args and args[0] == "bench":  # two-level commands: `teleop-studio bench <which>`
            cmd = tyro.extras.subcommand_cli_from_dict(BENCHES, args=args[1:], prog="teleop-studio bench")
        else:
            cmd = tyro.extras.subcommand_cli_from_dict(COMMANDS, args=args, prog="teleop-studio")
        run(cmd)
    except TeleopError as exc:
        print(f"teleop-studio: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from exc


if __name__ == "__main__":
    main()
