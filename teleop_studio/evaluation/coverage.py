"""Where the default synthetic demonstrations put Baxter's gripper, against where the pick-and-place trial happens.

A learned correspondence is only as good as its data where it is used. This counts the samples of the
default SYNTHETIC dataset (the data the shipped models were fitted on) whose gripper tip (forward kinematics
of the recorded joints, world frame) lies within 5 and 10 cm of the trial's key points: above box A (where
the operator lines up), at A (the grasp) and at zone B (the release), and how high above the table the tip
usually is. ``teleop-studio evaluate coverage`` prints it and writes flat JSON.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from teleop_studio.sim.scenes import PICK_BOX_A_XY_M, PICK_BOX_HALF_M, TABLE_TOP_Z_M, ZONE_B, pick_and_place_scene
from teleop_studio.trials.operator_policy import PolicyStyle

_RADII_CM = (5, 10)


def trial_points_world() -> dict[str, np.ndarray]:
    """The gripper tip's key places in a trial (world frame, metres), as the simulated operators aim for them."""
    style = PolicyStyle()
    box_z = TABLE_TOP_Z_M + PICK_BOX_HALF_M[2]
    grasp_z = box_z + style.grasp_height_m
    return {
        "a_hover": np.array([*PICK_BOX_A_XY_M, grasp_z + style.hover_m]),
        "a_grasp": np.array([*PICK_BOX_A_XY_M, grasp_z]),
        "b_release": np.array([*ZONE_B.center_xy_m, grasp_z]),
    }


def coverage(tips_world_m: np.ndarray) -> dict[str, float | int]:
    """Flat keys: the share of (n, 3) tips within each radius of each trial point, and the tip heights."""
    height = tips_world_m[:, 2] - TABLE_TOP_Z_M
    result: dict[str, float | int] = {"n_samples": len(tips_world_m)}
    for name, point in trial_points_world().items():
        distance = np.linalg.norm(tips_world_m - point, axis=1)
        for radius in _RADII_CM:
            result[f"share_within_{radius}cm_of_{name}"] = float(np.mean(distance < radius / 100))
    for q in (5, 25, 50, 75, 95):
        result[f"tip_height_above_table_p{q}_m"] = float(np.percentile(height, q))
    result["share_within_15cm_of_the_table_top"] = float(np.mean(height < 0.15))
    return result


def demonstration_tips_world_m(side: str) -> np.ndarray:
    """(n, 3) gripper tips of every default demonstrator's ``side``-arm session, world frame (deterministic)."""
    from teleop_studio.data.dataset import from_generated
    from teleop_studio.data.synthetic_correspondence import generate_correspondence
    from teleop_studio.models.correspondence.defaults import DEFAULT_DATA_SEED, DEFAULT_DEMONSTRATORS
    from teleop_studio.robot.kinematics import arm_kinematics

    data = generate_correspondence(n_demonstrators=DEFAULT_DEMONSTRATORS, seed=DEFAULT_DATA_SEED)
    joints = np.concatenate([d.targets_rad for d in from_generated(data, side)])  # (n, 7)
    T_base_tip = arm_kinematics(side).forward(joints)  # type: ignore[arg-type]  # (n, 4, 4); side is checked there
    return T_base_tip[:, :3, 3] + np.asarray(pick_and_place_scene().base_position_m)  # the base is only translated


def report(result: dict[str, float | int], side: str) -> str:
    lines = [
        f"Where the default demonstrations put the {side} gripper (SYNTHETIC data: seed 0, 11 demonstrators)",
        f"{'trial point':<12} " + " ".join(f"{f'within {r} cm':>12}" for r in _RADII_CM),
    ]
    for name in trial_points_world():
        shares = " ".join(f"{100 * float(result[f'share_within_{r}cm_of_{name}']):>11.2f}%" for r in _RADII_CM)
        lines.append(f"{name:<12} {shares}")
    lines.append(
        f"tip height above the table: median {result['tip_height_above_table_p50_m']:.2f} m; within 15 cm of it: "
        f"{100 * float(result['share_within_15cm_of_the_table_top']):.1f} % of {result['n_samples']} samples"
    )
    return "\n".join(lines)


def evaluate_coverage(side: str, out: Path | None) -> dict[str, float | int]:
    """Measure, print the table and (with ``out``) write the JSON; the trial's points are for the right arm."""
    result = coverage(demonstration_tips_world_m(side))
    print(report(result, side))
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        document = {"note": "SYNTHETIC demonstrations (seed 0, 11 demonstrators)", "arm": side, **result}
        out.write_text(json.dumps(document, indent=2) + "\n")
        print(f"wrote {out}")
    return result
