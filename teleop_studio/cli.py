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


@dataclass(frozen=True)
class BenchRecordCommand:
    """The control loop's rate with and without the MCAP recorder taking every stream; write rate and CPU."""

    json: Path | None = None
    duration_s: float = 5.0
    quick: bool = False


@dataclass(frozen=True)
class ReplayCommand:
    """Play a recorded session (MCAP) back: its operator drives the simulated robot again in the console."""

    file: tyro.conf.Positional[Path]
    loop: bool = False
    summary_only: bool = False  # print what the file holds (recovering a truncated file) and exit
    console_port: int = 8080
    headset_port: int = 8443
    sensors: bool = True
    duration_s: float | None = None


@dataclass(frozen=True)
class SynthCorrespondenceCommand:
    """Synthetic demonstrators and a trainer -> correspondence sessions in the console's MCAP format."""

    out: Path
    demonstrators: int = 11
    seed: int = 0


@dataclass(frozen=True)
class SynthHelp:
    """Synthetic data: `teleop-studio synth correspondence --out DIR`."""


from teleop_studio.bench.retarget_cli import BenchRetargetCommand  # noqa: E402  (configs only; cheap to import)
from teleop_studio.evaluation.cli import EvaluateCorrespondenceCommand, EvaluateCoverageCommand  # noqa: E402
from teleop_studio.serve import ServeConfig  # noqa: E402
from teleop_studio.trials.cli import TrialCommand  # noqa: E402


@dataclass(frozen=True)
class EvaluateHelp:
    """Offline evaluation: `teleop-studio evaluate correspondence --data DIR --out OUT`, `teleop-studio evaluate
    coverage --out FILE`."""


@dataclass(frozen=True)
class BenchHelp:
    """Benchmarks: `teleop-studio bench {sim,loop,record,retarget} --json FILE`."""


COMMANDS: dict[str, Callable[..., object]] = {
    "serve": ServeConfig,
    "replay": ReplayCommand,
    "demo": DemoCommand,
    "bench": BenchHelp,
    "synth": SynthHelp,
    "evaluate": EvaluateHelp,
    "trial": TrialCommand,
}
EVALUATES: dict[str, Callable[..., object]] = {
    "correspondence": EvaluateCorrespondenceCommand,
    "coverage": EvaluateCoverageCommand,
}
SYNTHS: dict[str, Callable[..., object]] = {"correspondence": SynthCorrespondenceCommand}
BENCHES: dict[str, Callable[..., object]] = {
    "sim": BenchSimCommand,
    "loop": BenchLoopCommand,
    "record": BenchRecordCommand,
    "retarget": BenchRetargetCommand,
}
GROUPS: dict[str, dict[str, Callable[..., object]]] = {"bench": BENCHES, "synth": SYNTHS, "evaluate": EVALUATES}


def run(cmd: object) -> None:
    runner = getattr(cmd, "run", None)
    if callable(runner):  # newer commands carry their own run(), which imports the work lazily
        runner()
    elif isinstance(cmd, ServeConfig):
        from teleop_studio.serve import serve

        serve(cmd)
    elif isinstance(cmd, DemoCommand):
        from teleop_studio.demo import main_demo

        if not main_demo(cmd.out, cmd.json, cmd.sensors).success:
            raise SystemExit(1)
    elif isinstance(cmd, BenchSimCommand):
        from teleop_studio.bench.sim import main_bench_sim

        main_bench_sim(cmd)
    elif isinstance(cmd, SynthCorrespondenceCommand):
        from teleop_studio.data.synthetic_correspondence import generate_correspondence
        from teleop_studio.data.synthetic_mcap import write_dataset_mcap

        print(f"generating {cmd.demonstrators} synthetic demonstrators (seed {cmd.seed}); the data is SYNTHETIC")
        data = generate_correspondence(n_demonstrators=cmd.demonstrators, seed=cmd.seed)
        paths = write_dataset_mcap(data, cmd.out)
        right, left = data.sample_count("right"), data.sample_count("left")
        print(f"wrote {len(paths)} sessions to {cmd.out}: {right} right-arm and {left} left-arm samples at 40 Hz")
    elif isinstance(cmd, ReplayCommand):
        from teleop_studio.replay_cli import main_replay

        main_replay(cmd)
    elif isinstance(cmd, BenchRecordCommand):
        from teleop_studio.bench.record import bench_record
        from teleop_studio.bench.report import machine_info, print_table, write_json

        results = {**machine_info(), **bench_record(1.5 if cmd.quick else cmd.duration_s)}
        print_table("bench record (real 120 Hz loop; all streams at the studio's rates)", results)
        write_json(cmd.json, results)
    elif isinstance(cmd, BenchLoopCommand):
        from teleop_studio.bench.loop_cli import main_bench_loop

        main_bench_loop(cmd)
    else:  # pragma: no cover - only the registered types reach here
        raise TeleopError(f"unknown command {cmd!r}; choose one of {sorted(COMMANDS)}")


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else list(argv)
    try:  # configs validate themselves while tyro builds them, so parsing can raise our errors too
        if args and args[0] in GROUPS:  # two-level commands: `teleop-studio bench <which>`
            group = GROUPS[args[0]]
            cmd = tyro.extras.subcommand_cli_from_dict(group, args=args[1:], prog=f"teleop-studio {args[0]}")
        else:
            cmd = tyro.extras.subcommand_cli_from_dict(COMMANDS, args=args, prog="teleop-studio")
        run(cmd)
    except TeleopError as exc:
        print(f"teleop-studio: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from exc


if __name__ == "__main__":
    main()
