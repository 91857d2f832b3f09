"""What a simulated teleoperator is trying to do next in the pick-and-place task, from what they see.

The policy is the person's task plan, not their motor control: given what they *perceive* (the gripper
tip and the box, seen late and imprecisely), it names the point they watch (``tip`` or ``box``), where they
want it, how close is close enough, and whether the trigger is held. The hand movements that get the
watched point there are :mod:`teleop_studio.trials.hand_motion`'s job.

The plan: reach above the box, turn the gripper upright (the box is narrow and tall: a tilted gripper meets
it with a finger and tips it), descend around it (lining up again before going lower when off to one side),
close, lift and check the box comes along (a miss: open, back off, re-approach), carry it over zone B, lower
it to the table, wait until it is seen resting there, open, retreat. The person gives up after too many
misses or when nothing they do brings the watched point closer, or the gripper more upright, for
``patience_s``; when turning the hand stops helping (``turn_settle_s``) they go on with the
gripper as it is.
Positions are in the world frame (the robot's axes; the operator sees the robot in VR from behind).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from teleop_studio.trials.mental_model import matrix_from_rotvec as rotvec_matrix
from teleop_studio.trials.mental_model import rotvec_from_matrix

Phase = Literal["reach", "descend", "close", "lift", "carry", "lower", "release", "retreat", "done", "backoff"]
Watched = Literal["tip", "box"]
# A box seen to move this far (well above the ~2-4 mm a person misjudges a position by) or lean this much
# has been touched.
_PUSHED_M, _TIPPING_DEG = 0.008, 8.0
_STANDING_DEG = 5.0  # a box leaning less than this stands when let go (it tips past ~22 degrees)
_RESTING_M = 0.004  # a box seen to move less than this (about twice a look's misjudgement) is resting
_PHASES = ("reach", "descend", "close", "lift", "carry", "lower", "release", "retreat", "done", "backoff")


@dataclass(frozen=True)
class Percept:
    """One look at the scene (already delayed and noisy): world positions in metres."""

    t_s: float  # when the seen state was true (the delay already subtracted)
    tip_m: np.ndarray  # (3,) the point between the gripper fingers
    box_m: np.ndarray  # (3,) the box centre
    box_tilt_deg: float = 0.0  # how far the box leans from upright
    R_tip: np.ndarray | None = None  # (3, 3) the gripper's orientation (world), if the person watches it


@dataclass(frozen=True)
class TaskGeometry:
    """What the person knows of the scene: the table, the box size, zone B."""

    table_top_z_m: float
    box_half_height_m: float
    zone_center_xy_m: tuple[float, float]
    zone_half_size_xy_m: tuple[float, float]
    # (3, 3) world orientation of a gripper that grasps the box: upright, fingers across it (the neutral
    # pose's). None: the person does not mind the gripper's orientation.
    grasp_R_world: np.ndarray | None = None


@dataclass(frozen=True)
class PolicyStyle:
    """The task-level habits of one person (their motor habits live in ``HandStyle``)."""

    hover_m: float = 0.08  # tip above the box centre before descending
    travel_clearance_m: float = 0.06  # extra height while still travelling toward the box
    align_tolerance_m: float = 0.006  # horizontal precision above the box before going down
    grasp_tolerance_m: float = 0.008  # horizontal distance of the tip from the box centre at which they close
    grasp_depth_tolerance_m: float = 0.015  # the fingers are long: height matters less
    grasp_height_m: float = 0.01  # aim the tip a little above the box centre, clear of the table
    grasp_wait_s: float = 0.4  # holding still after pulling the trigger, for the fingers to close
    lift_m: float = 0.10  # how far they lift before carrying
    carry_clearance_m: float = 0.08  # box bottom above the table while carrying
    place_tolerance_m: float = 0.02  # box centre within this of zone B's centre (horizontally) to lower it
    pre_place_m: float = 0.025  # box bottom above the table before the last, slow centimetres
    release_height_m: float = 0.003  # box bottom above the table they aim for before opening (just touching)
    release_wait_s: float = 0.4
    # Before opening, the box must be seen resting: down and within _RESTING_M of where it was, this long (a
    # person does not let go of a tall box that is still moving; dropped from a centimetre with some sideways
    # speed it falls over).
    resting_before_release_s: float = 0.25
    max_attempts: int = 6
    patience_s: float = 20.0
    upright_tolerance_deg: float = 8.0  # gripper orientation error they accept before going down
    turn_settle_s: float = 4.0  # turning the hand stopped helping this long ago: make do with what it is


@dataclass(frozen=True)
class Intent:
    """What the person wants right now."""

    phase: Phase
    watched: Watched
    goal_m: np.ndarray  # (3,) where they want the watched point (world)
    tolerance_m: float  # close enough: no correction below this error
    trigger: float  # 0..1
    hold_still: bool = False  # waiting (fingers closing, box settling): no new movement
    gave_up: str | None = None


@dataclass(frozen=True)
class _Memory:
    phase: Phase
    since_s: float
    attempts: int = 0
    anchor_m: np.ndarray | None = None  # phase-specific: where the box was when descending, the tip at close
    best_error_m: float = np.inf
    best_at_s: float = 0.0
    resting_since_s: float = 0.0  # lowering: when the box was first seen resting where it is now (anchor_m)


class TaskPolicy:
    """The pick-and-place plan as a small state machine over percepts; one instance per trial."""

    def __init__(self, geometry: TaskGeometry, style: PolicyStyle | None = None):
        self.geometry = geometry
        self.style = style or PolicyStyle()
        self._m = _Memory(phase="reach", since_s=0.0)
        self._settled = True
        self._turn_error_deg = np.inf
        self._best_turn_error_deg = np.inf  # the smallest gripper orientation error seen so far
        self._turn_improved_at_s = 0.0

    @property
    def phase(self) -> Phase:
        return self._m.phase

    @property
    def attempts(self) -> int:
        return self._m.attempts

    def decide(self, now_s: float, seen: Percept, settled: bool = True) -> Intent:
        """The intent at ``now_s`` given the latest look ``seen``; may advance the plan.

        ``settled``: the hand is still (its last stroke is over). Judgements of precision ("above the box",
        "around it") wait for it, since a point seen late while moving only passes by; reactions to the box
        being pushed do not wait.
        """
        self._settled = settled
        self._watch_orientation(now_s, seen)
        for _ in range(len(_PHASES)):  # a transition may make the next phase's condition true at once
            intent = self._intent(now_s, seen)
            if intent is not None:
                return self._watch_progress(now_s, seen, intent)
        return Intent(self._m.phase, "tip", seen.tip_m, 1.0, 0.0, hold_still=True)  # decide again next look

    # -- the plan ----------------------------------------------------------------------------------------
    def _intent(self, now: float, seen: Percept) -> Intent | None:
        """This phase's intent, or None after moving to another phase (then ask again)."""
        g, s, m = self.geometry, self.style, self._m
        grasp_point = seen.box_m + np.array([0.0, 0.0, s.grasp_height_m])
        hover = grasp_point + np.array([0.0, 0.0, s.hover_m])
        if m.phase == "reach":
            aligned = _horizontal(hover - seen.tip_m) < s.align_tolerance_m and abs(hover[2] - seen.tip_m[2]) < 0.03
            if aligned and self._settled and self._upright_enough(now):
                return self._go("descend", now, anchor=seen.box_m.copy())
            far = _horizontal(hover - seen.tip_m) > 0.03  # still travelling: aim higher, clear of the box top
            goal = hover + np.array([0.0, 0.0, s.travel_clearance_m if far else 0.0])
            if far and seen.tip_m[2] < goal[2] - 0.04:  # low and away from the box: up first, then across
                goal = np.array([seen.tip_m[0], seen.tip_m[1], goal[2]])
            return Intent("reach", "tip", goal, 0.5 * s.align_tolerance_m, 0.0)
        if m.phase == "descend":
            assert m.anchor_m is not None
            error = grasp_point - seen.tip_m
            around = _horizontal(error) < s.grasp_tolerance_m and abs(error[2]) < s.grasp_depth_tolerance_m
            disturbed = _horizontal(seen.box_m - m.anchor_m) > _PUSHED_M or seen.box_tilt_deg > _TIPPING_DEG
            if around and (disturbed or (self._settled and _horizontal(error) < 0.7 * s.grasp_tolerance_m)):
                return self._go("close", now, attempts=m.attempts + 1)  # there, or touching it: grab now
            if disturbed and seen.tip_m[2] < seen.box_m[2] + 0.05:  # pushing it, not around it: rise, line up
                return self._go("backoff", now)
            box_top = seen.box_m[2] + g.box_half_height_m
            if _horizontal(error) > s.grasp_tolerance_m and seen.tip_m[2] > box_top:  # off to one side: line up
                return Intent("descend", "tip", np.array([*grasp_point[:2], seen.tip_m[2]]), 0.004, 0.0)
            if seen.tip_m[2] > grasp_point[2] + 0.035:  # most of the way down first, then the last bit slowly
                return Intent("descend", "tip", grasp_point + np.array([0.0, 0.0, 0.025]), 0.004, 0.0)
            return Intent("descend", "tip", grasp_point, 0.5 * s.grasp_tolerance_m, 0.0)
        if m.phase == "close":
            if now - m.since_s >= s.grasp_wait_s:
                return self._go("lift", now, anchor=seen.tip_m.copy())
            return Intent("close", "tip", seen.tip_m, 1.0, 1.0, hold_still=True)
        if m.phase == "lift":
            assert m.anchor_m is not None
            box_bottom = seen.box_m[2] - g.box_half_height_m
            if seen.tip_m[2] - m.anchor_m[2] > 0.03:  # high enough to tell whether the box came along
                if box_bottom - g.table_top_z_m > 0.015 and np.linalg.norm(seen.box_m - seen.tip_m) < 0.04:
                    return self._go("carry", now)
                if m.attempts >= s.max_attempts:
                    return self._give_up(f"missed the box {m.attempts} times")
                return self._go("backoff", now)
            return Intent("lift", "tip", m.anchor_m + np.array([0.0, 0.0, s.lift_m]), 0.01, 1.0)
        if m.phase == "carry":
            if self._lost(seen):
                return self._go("reach", now)
            carry_z = g.table_top_z_m + s.carry_clearance_m + g.box_half_height_m
            above_b = np.array([*g.zone_center_xy_m, carry_z])
            if _horizontal(above_b - seen.box_m) < s.place_tolerance_m:
                return self._go("lower", now)
            return Intent("carry", "box", above_b, 0.5 * s.place_tolerance_m, 1.0)
        if m.phase == "lower":  # down to just above the table, then the last centimetres slowly, then let go
            if self._lost(seen):
                return self._go("reach", now)
            box_bottom = seen.box_m[2] - g.box_half_height_m
            height = box_bottom - g.table_top_z_m
            if height > s.pre_place_m + 0.01:
                goal = np.array([*g.zone_center_xy_m, g.table_top_z_m + g.box_half_height_m + s.pre_place_m])
                return Intent("lower", "box", goal, 0.005, 1.0)
            place = np.array([*g.zone_center_xy_m, g.table_top_z_m + g.box_half_height_m + s.release_height_m])
            inside = _horizontal(place - seen.box_m) < 1.5 * s.place_tolerance_m
            # A tall box let go while it leans falls over: first turn it upright (or make do, as above).
            upright = seen.box_tilt_deg < _STANDING_DEG or now - self._turn_improved_at_s > s.turn_settle_s
            down = height < s.release_height_m + 0.004 and inside and upright
            resting = down and m.anchor_m is not None and float(np.linalg.norm(seen.box_m - m.anchor_m)) < _RESTING_M
            if resting and now - m.resting_since_s >= s.resting_before_release_s:  # seen resting long enough
                return self._go("release", now)
            if not resting:  # (re)start the wait from this look
                self._m = replace(m, anchor_m=seen.box_m.copy() if down else None, resting_since_s=now)
            return Intent("lower", "box", place, 0.003, 1.0)
        if m.phase == "release":
            if now - m.since_s >= s.release_wait_s:
                return self._go("retreat", now, anchor=seen.tip_m.copy())
            return Intent("release", "tip", seen.tip_m, 1.0, 0.0, hold_still=True)
        if m.phase == "retreat":
            assert m.anchor_m is not None
            goal = m.anchor_m + np.array([0.0, 0.0, 0.10])
            if seen.tip_m[2] > m.anchor_m[2] + 0.07:
                return self._go("done", now)
            return Intent("retreat", "tip", goal, 0.02, 0.0)
        if m.phase == "done":
            return Intent("done", "tip", seen.tip_m, 1.0, 0.0, hold_still=True)
        # backoff: open and rise above where the box is, then line up again
        if seen.tip_m[2] > hover[2] - 0.02:
            return self._go("reach", now)
        return Intent("backoff", "tip", np.array([seen.tip_m[0], seen.tip_m[1], hover[2] + 0.01]), 0.015, 0.0)

    # -- the gripper's orientation --------------------------------------------------------------------------
    def turn_error(self, seen: Percept) -> np.ndarray | None:
        """(3,) rotation vector (world, rad) that would turn the gripper as seen into the grasping orientation."""
        if seen.R_tip is None or self.geometry.grasp_R_world is None:
            return None
        return grasp_turn_error(self.geometry.grasp_R_world, np.asarray(seen.R_tip))

    def _watch_orientation(self, now: float, seen: Percept) -> None:
        error = self.turn_error(seen)
        if error is None:
            return
        degrees = float(np.degrees(np.linalg.norm(error)))
        self._turn_error_deg = degrees
        if degrees < self._best_turn_error_deg - 2.0:  # a visible improvement, beyond a look's misjudgement
            self._best_turn_error_deg = degrees
            self._turn_improved_at_s = now

    def _upright_enough(self, now: float) -> bool:
        """Upright within tolerance, or turning the hand has stopped helping: go with what the gripper does."""
        if self.geometry.grasp_R_world is None or not np.isfinite(self._best_turn_error_deg):
            return True
        if self._turn_error_deg <= self.style.upright_tolerance_deg:
            return True
        return now - self._turn_improved_at_s > self.style.turn_settle_s

    def _lost(self, seen: Percept) -> bool:
        return bool(np.linalg.norm(seen.box_m - seen.tip_m) > 0.06)

    def _go(
        self, phase: Phase, now: float, anchor: np.ndarray | None = None, attempts: int | None = None
    ) -> Intent | None:
        """Move to ``phase``; returns None so that ``decide`` asks the new phase at once."""
        self._m = _Memory(
            phase=phase,
            since_s=now,
            attempts=self._m.attempts if attempts is None else attempts,
            anchor_m=anchor,
            best_at_s=now,
        )
        return None

    def _give_up(self, why: str) -> Intent:
        return Intent(self._m.phase, "tip", np.zeros(3), 1.0, 0.0, hold_still=True, gave_up=why)

    def _watch_progress(self, now: float, seen: Percept, intent: Intent) -> Intent:
        """Patience: the watched point must get at least 1 cm closer to its goal every ``patience_s``."""
        if intent.hold_still or intent.gave_up is not None:
            return intent
        point = seen.tip_m if intent.watched == "tip" else seen.box_m
        error = float(np.linalg.norm(intent.goal_m - point))
        m = self._m
        turning_helps = now - self._turn_improved_at_s < 1e-9  # the gripper's orientation just got better
        if error < m.best_error_m - 0.01 or error <= intent.tolerance_m or turning_helps:
            self._m = replace(m, best_error_m=min(error, m.best_error_m), best_at_s=now)
        elif now - m.best_at_s > self.style.patience_s:
            return replace(
                intent,
                gave_up=f"no progress for {self.style.patience_s:g} s in phase {m.phase!r} "
                f"(the {intent.watched} stays {error * 100:.0f} cm from where they want it)",
            )
        return intent


def grasp_turn_error(R_goal: np.ndarray, R_tip: np.ndarray) -> np.ndarray:
    """(3,) world rotation vector (rad) that brings a gripper turned ``R_tip`` (3, 3) into a grasping pose like
    ``R_goal`` (3, 3): its pointing axis onto the goal's (the tilt), then its fingers across the box, where a
    quarter turn about the vertical makes no difference (the box's footprint is square)."""
    axis = int(np.argmin(R_goal[2]))  # the column that points down: the gripper's pointing axis
    a, b = R_tip[:, axis], R_goal[:, axis]
    cross, cos = np.cross(a, b), float(np.clip(a @ b, -1.0, 1.0))
    sin = float(np.linalg.norm(cross))
    tilt = cross / sin * float(np.arctan2(sin, cos)) if sin > 1e-9 else np.zeros(3)  # (3,)
    R_tilted = rotvec_matrix(tilt) @ R_tip
    finger = (axis + 1) % 3
    f, g = R_tilted[:, finger], R_goal[:, finger]
    yaw = float(np.arctan2(np.cross(f, g) @ b, f @ g))
    yaw = (yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4  # the nearest quarter turn
    return rotvec_from_matrix(rotvec_matrix(yaw * b) @ rotvec_matrix(tilt))


def _horizontal(v: np.ndarray) -> float:
    return float(np.hypot(v[0], v[1]))
