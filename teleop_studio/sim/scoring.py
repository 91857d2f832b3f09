"""Scoring primitives for pick-and-place: lifted, inside zone B, knocked over, and the clock.

Tolerances (stated once, here):
- *lifted*: the box's lowest point is at least ``LIFT_CLEARANCE_M`` (2 cm) above the table top;
- *in zone*: the box centre's x and y lie inside zone B's rectangle grown by ``ZONE_TOLERANCE_M`` (1 cm),
  and the box rests on the table (lowest point within ``RESTING_TOLERANCE_M``, 1.5 cm, of the top);
- *knocked over*: the box's up axis is tilted more than ``TIPPED_DEG`` (45 degrees) from vertical.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from teleop_studio.errors import SceneError
from teleop_studio.geometry import matrix_from_quat_wxyz
from teleop_studio.sim.scenes import Zone
from teleop_studio.sim.world import SimWorld

LIFT_CLEARANCE_M = 0.02
ZONE_TOLERANCE_M = 0.01
RESTING_TOLERANCE_M = 0.015
TIPPED_DEG = 45.0


def box_lifted(world: SimWorld, name: str, table_top_z_m: float) -> bool:
    lo, _ = world.object_aabb(name)
    return bool(lo[2] >= table_top_z_m + LIFT_CLEARANCE_M)


def box_resting_on_table(world: SimWorld, name: str, table_top_z_m: float) -> bool:
    lo, _ = world.object_aabb(name)
    return bool(abs(lo[2] - table_top_z_m) <= RESTING_TOLERANCE_M)


def inside_zone(position_m: np.ndarray, zone: Zone, tolerance_m: float = ZONE_TOLERANCE_M) -> bool:
    dx = abs(float(position_m[0]) - zone.center_xy_m[0])
    dy = abs(float(position_m[1]) - zone.center_xy_m[1])
    return dx <= zone.half_size_xy_m[0] + tolerance_m and dy <= zone.half_size_xy_m[1] + tolerance_m


def tilt_deg(quat_wxyz: np.ndarray) -> float:
    """Angle between an object's z axis and the world's up."""
    up = matrix_from_quat_wxyz(quat_wxyz)[:, 2]
    return float(np.degrees(np.arccos(np.clip(up[2], -1.0, 1.0))))


@dataclass(frozen=True)
class PickPlaceStatus:
    elapsed_s: float
    lifted: bool
    ever_lifted: bool
    held: bool
    in_zone: bool
    knocked_over: bool
    dropped: bool  # was lifted, is no longer held, and lies outside zone B
    success: bool  # resting inside zone B, released, upright


class PickPlaceScorer:
    """Watches one pick-and-place attempt; call ``update`` after physics steps."""

    def __init__(self, world: SimWorld, start_time_s: float | None = None):
        scene = world.scene
        if scene.target_object is None or scene.target_zone is None or scene.table_top_z_m is None:
            raise SceneError(f"scene {scene.name!r} has no pick-and-place target; use the 'pick_and_place' scene")
        self.world = world
        self.box, self.zone, self.table_top_z_m = scene.target_object, scene.target_zone, scene.table_top_z_m
        self.start_time_s = world.sim_time_s if start_time_s is None else start_time_s
        self._ever_lifted = False

    def update(self) -> PickPlaceStatus:
        w = self.world
        pos, quat = w.object_pose(self.box)
        lifted = box_lifted(w, self.box, self.table_top_z_m)
        self._ever_lifted |= lifted
        held = any(w.grasp.holding(side) == self.box for side in ("left", "right"))
        resting = box_resting_on_table(w, self.box, self.table_top_z_m)
        in_zone = inside_zone(pos, self.zone) and resting
        tipped = tilt_deg(quat) > TIPPED_DEG
        fallen = not held and not lifted and not in_zone
        return PickPlaceStatus(
            elapsed_s=w.sim_time_s - self.start_time_s,
            lifted=lifted,
            ever_lifted=self._ever_lifted,
            held=held,
            in_zone=in_zone,
            knocked_over=tipped,
            dropped=self._ever_lifted and fallen,
            success=in_zone and not held and not tipped,
        )
