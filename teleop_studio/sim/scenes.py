"""The scenes the studio ships: what stands where, in the world frame (z up, floor at z = 0).

Baxter's ``base`` frame sits 0.926 m above the floor (the pedestal's height), facing +x. Tables are 0.75 m
high, so the table top is 0.176 m below the robot base and Baxter's neutral grippers hover ~0.29 m above it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from teleop_studio.errors import SceneError
from teleop_studio.types import ObjectSpec

SceneName = Literal["pick_and_place", "kitchen_island", "reach"]
BASE_HEIGHT_M = 0.926
TABLE_TOP_Z_M = 0.75
_TABLE_THICKNESS_M = 0.04


@dataclass(frozen=True)
class Zone:
    """An axis-aligned target rectangle on the table (world frame)."""

    center_xy_m: tuple[float, float]
    half_size_xy_m: tuple[float, float]


@dataclass(frozen=True)
class SceneSpec:
    """A complete scene: the robot's base placement plus every object."""

    name: SceneName
    base_position_m: tuple[float, float, float]
    objects: tuple[ObjectSpec, ...]
    table_top_z_m: float | None = None
    target_object: str | None = None  # the pick-and-place box
    target_zone: Zone | None = None  # zone B
    viewer_eye_m: tuple[float, float, float] | None = None  # a standing operator's eye, for gaze studies
    notes: str = ""

    def object(self, name: str) -> ObjectSpec:
        for spec in self.objects:
            if spec.name == name:
                return spec
        raise SceneError(f"scene {self.name!r} has no object {name!r}; it has {[o.name for o in self.objects]}")

    def object_index(self, name: str) -> int:
        return [o.name for o in self.objects].index(self.object(name).name)


def _table(center_x: float, center_y: float, half_x: float, half_y: float, name: str = "table") -> ObjectSpec:
    return ObjectSpec(
        name=name,
        shape="box",
        size_m=(half_x, half_y, _TABLE_THICKNESS_M / 2),
        rgba=(0.55, 0.40, 0.28, 1.0),
        position_m=(center_x, center_y, TABLE_TOP_Z_M - _TABLE_THICKNESS_M / 2),
    )


# The box must fit Baxter's electric gripper with its narrow fingers: ~34 mm between the open finger pads.
PICK_BOX_HALF_M = (0.0125, 0.0125, 0.03)
PICK_BOX_A_XY_M = (0.68, -0.32)
ZONE_B = Zone(center_xy_m=(0.72, -0.02), half_size_xy_m=(0.06, 0.06))


def pick_and_place_scene(box_xy_m: tuple[float, float] = PICK_BOX_A_XY_M, zone: Zone = ZONE_B) -> SceneSpec:
    """The correspondence seed's trial: a small box at A and a marked zone B, both for the right arm."""
    box = ObjectSpec(
        name="box",
        shape="box",
        size_m=PICK_BOX_HALF_M,
        rgba=(0.85, 0.15, 0.12, 1.0),
        position_m=(box_xy_m[0], box_xy_m[1], TABLE_TOP_Z_M + PICK_BOX_HALF_M[2] + 1e-4),
        mass_kg=0.05,
        lateral_friction=1.2,
    )
    marker = ObjectSpec(
        name="zone_b",
        shape="box",
        size_m=(zone.half_size_xy_m[0], zone.half_size_xy_m[1], 0.001),
        rgba=(0.15, 0.75, 0.25, 1.0),
        position_m=(zone.center_xy_m[0], zone.center_xy_m[1], TABLE_TOP_Z_M + 0.001),
        collides=False,
    )
    return SceneSpec(
        name="pick_and_place",
        base_position_m=(0.0, 0.0, BASE_HEIGHT_M),
        objects=(_table(0.85, 0.0, 0.35, 0.6), box, marker),
        table_top_z_m=TABLE_TOP_Z_M,
        target_object="box",
        target_zone=zone,
        notes="box at A, green zone B; right-arm pick-and-place as in the correspondence seed's Table IV",
    )


# The RIVR study's ten objects: (name, shape, size, rgba, xy on the island). Sizes are everyday ones.
_KITCHEN_OBJECTS: tuple[
    tuple[str, str, tuple[float, ...], tuple[float, float, float, float], tuple[float, float]], ...
] = (
    ("lettuce", "sphere", (0.075,), (0.40, 0.75, 0.25, 1.0), (0.70, -0.40)),
    ("tomato", "sphere", (0.035,), (0.85, 0.12, 0.10, 1.0), (0.62, -0.24)),
    ("bowl", "cylinder", (0.09, 0.07), (0.92, 0.90, 0.85, 1.0), (0.80, -0.18)),
    ("bread", "box", (0.12, 0.05, 0.045), (0.78, 0.55, 0.25, 1.0), (0.95, -0.30)),
    ("apple", "sphere", (0.04,), (0.75, 0.10, 0.12, 1.0), (0.64, 0.02)),
    ("mug", "cylinder", (0.045, 0.10), (0.20, 0.35, 0.75, 1.0), (0.76, 0.08)),
    ("water_bottle", "cylinder", (0.035, 0.24), (0.55, 0.80, 0.95, 0.9), (0.90, 0.12)),
    ("drill", "box", (0.09, 0.035, 0.11), (0.95, 0.70, 0.05, 1.0), (0.70, 0.30)),
    ("hammer", "box", (0.16, 0.02, 0.016), (0.45, 0.30, 0.20, 1.0), (0.92, 0.34)),
    ("first_aid_kit", "box", (0.11, 0.08, 0.045), (0.92, 0.92, 0.92, 1.0), (1.05, 0.05)),
)


def kitchen_island_scene() -> SceneSpec:
    """The RIVR seed's study: ten objects on an island between Baxter and a standing person.

    The person stands on the far side (x = 1.9 m) facing the robot, eyes at 1.65 m; several objects sit
    within 20 degrees of each other from there, which is what makes head-pose gaze ambiguous.
    """
    objects = [_table(0.85, 0.0, 0.40, 0.75, name="island")]
    for name, shape, size, rgba, (x, y) in _KITCHEN_OBJECTS:
        half_height = {"sphere": size[0], "cylinder": size[-1] / 2, "box": size[-1]}[shape]
        objects.append(
            ObjectSpec(
                name=name,
                shape=shape,  # type: ignore[arg-type]
                size_m=size,
                rgba=rgba,
                position_m=(x, y, TABLE_TOP_Z_M + half_height + 1e-4),
                mass_kg=0.2,
            )
        )
    return SceneSpec(
        name="kitchen_island",
        base_position_m=(0.0, 0.0, BASE_HEIGHT_M),
        objects=tuple(objects),
        table_top_z_m=TABLE_TOP_Z_M,
        viewer_eye_m=(1.9, 0.0, 1.65),
        notes="the RIVR seed's kitchen island with its ten objects",
    )


def reach_scene(goal_m: tuple[float, float, float] = (0.75, -0.25, 1.10)) -> SceneSpec:
    """Goal reaching (the RL seed): Baxter alone with a visual goal sphere that nothing collides with."""
    goal = ObjectSpec(
        name="goal", shape="sphere", size_m=(0.025,), rgba=(0.1, 0.6, 0.95, 0.8), position_m=goal_m, collides=False
    )
    return SceneSpec(name="reach", base_position_m=(0.0, 0.0, BASE_HEIGHT_M), objects=(goal,), notes="goal reaching")


SCENES = {"pick_and_place": pick_and_place_scene, "kitchen_island": kitchen_island_scene, "reach": reach_scene}


def make_scene(name: str) -> SceneSpec:
    """Build a scene by name; the error lists the valid names."""
    if name not in SCENES:
        raise SceneError(f"unknown scene {name!r}; choose one of {sorted(SCENES)}")
    return SCENES[name]()  # type: ignore[operator]


def angle_between_from_deg(eye_m: np.ndarray, a_m: np.ndarray, b_m: np.ndarray) -> float:
    """Angle (degrees) between the directions from an eye to two points."""
    da, db = np.asarray(a_m) - eye_m, np.asarray(b_m) - eye_m
    cos = float(np.dot(da, db) / (np.linalg.norm(da) * np.linalg.norm(db)))
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


__all__ = [
    "SCENES",
    "SceneName",
    "SceneSpec",
    "Zone",
    "angle_between_from_deg",
    "kitchen_island_scene",
    "make_scene",
    "pick_and_place_scene",
    "reach_scene",
]
