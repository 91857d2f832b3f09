"""Figure 4: the held-out trajectory's end-effector position and quaternion over time, truth against the
linear regression and the deep network (or whichever of them were evaluated)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from teleop_studio.evaluation._metrics import QUAT_COMPONENTS
from teleop_studio.evaluation._scores import ArmScores, TrajectoryPaths

if TYPE_CHECKING:
    from matplotlib.axes import Axes

RATE_HZ = 40.0  # the sessions' sample rate (seed Sec. IV-B)
_STYLES = {"truth": ("black", "-", 1.6), "linear": ("tab:red", "--", 1.1), "deep": ("tab:blue", "-", 1.1)}
_QUAT_COLUMN = {"w": 0, "x": 1, "y": 2, "z": 3}  # wxyz storage


def plotted_kinds(arm: ArmScores) -> list[str]:
    """Linear and deep as in the seed; without either, every evaluated kind."""
    seed_pair: list[str] = [k for k in ("linear", "deep") if k in arm.kinds]
    return seed_pair or list(arm.kinds)


def write_figure4(path: Path, arm: ArmScores, labels: dict[str, str], held_out: str, synthetic: bool) -> Path:
    from matplotlib.figure import Figure  # the object API draws with Agg and touches no global pyplot state

    paths = arm.paths
    t_s = np.arange(len(paths.truth_position_m)) / RATE_HZ  # (P,)
    fig = Figure(figsize=(12, 11), layout="constrained")
    axes = fig.subplots(4, 2, sharex=True)
    series: list[tuple[str, str, np.ndarray, np.ndarray]] = [("truth", "Ground truth", *_curves(paths, None))]
    series += [(k, labels[k], *_curves(paths, k)) for k in plotted_kinds(arm)]
    for i, axis_name in enumerate("xyz"):
        for key, label, position_m, _ in series:
            _line(axes[i, 0], t_s, position_m[:, i], key, label)
        axes[i, 0].set_ylabel(f"{axis_name}_t (m)")
    for i, component in enumerate(QUAT_COMPONENTS):
        for key, label, _, quat_wxyz in series:
            _line(axes[i, 1], t_s, quat_wxyz[:, _QUAT_COLUMN[component]], key, label)
        axes[i, 1].set_ylabel(f"{component}_r")
    axes[3, 0].set_visible(False)
    axes[2, 0].xaxis.set_tick_params(labelbottom=True)
    axes[2, 0].set_xlabel("time (s)")
    axes[3, 1].set_xlabel("time (s)")
    axes[0, 0].legend(loc="best", fontsize=8)
    data = "SYNTHETIC data" if synthetic else "recorded data"
    fig.suptitle(f"Figure 4 ({arm.side} arm, {data}): end effector on {held_out}'s first {len(t_s)} poses")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _curves(paths: TrajectoryPaths, kind: str | None) -> tuple[np.ndarray, np.ndarray]:
    if kind is None:
        return paths.truth_position_m, paths.truth_quat_wxyz
    return paths.position_m[kind], paths.quat_wxyz[kind]


def _line(ax: Axes, t_s: np.ndarray, values: np.ndarray, key: str, label: str) -> None:
    color, style, width = _STYLES.get(key, (None, ":", 1.0))
    ax.plot(t_s, values, color=color, linestyle=style, linewidth=width, label=label)
