"""How a simulated teleoperator moves the hand: intermittent minimum-jerk corrections of a seen error.

Human visually guided movement is a series of discrete sub-movements, each a minimum-jerk stroke, planned
from what was seen a visual-motor delay ago. The operator turns the error they see into a hand motion
through their mental model of the mapping (:mod:`~teleop_studio.trials.mental_model`); this module plays a
fraction (``servo_gain``) of it as one stroke, and keeps the record of engaged hand motion the forward
model needs to act on a late view. Endpoints scatter in proportion to the stroke (signal-dependent motor
noise).

With a clutched (relative) retargeter the person re-clutches when a stroke would leave their comfortable
reach: release the deadman, bring the hand back toward the body, engage again; hand motion while released
is known not to move the robot.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from teleop_studio.trials.operator_body import OperatorBody


@dataclass(frozen=True)
class HandStyle:
    """One person's motor habits."""

    speed_m_s: float = 0.3  # mean speed of a stroke (amplitude / duration)
    min_stroke_s: float = 0.3  # shortest stroke (small corrections still take this long)
    dwell_s: float = 0.15  # between strokes: look, decide
    servo_gain: float = 0.85  # fraction of the (predicted) error one stroke corrects
    motor_noise: float = 0.06  # endpoint scatter, std as a fraction of the stroke length
    motor_noise_floor_m: float = 0.0015
    turn_speed_rad_s: float = 1.2  # mean angular speed of a wrist turn
    max_turn_rad: float = 1.0  # how far the hand turns from its habitual orientation, at most
    comfort_reach: float = 0.92  # fraction of the arm's reach beyond which a clutching person re-clutches
    workspace_radius_m: float = 0.35  # the hand stays within this of the neutral pose


@dataclass(frozen=True)
class _Stroke:
    t0_s: float
    duration_s: float
    start_m: np.ndarray  # (3,) wrist, operator frame
    end_m: np.ndarray
    engaged: bool  # deadman held during this stroke


def _min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


class HandController:
    """Plans and plays the strokes of one hand; the wrist position at any time, and the deadman state."""

    def __init__(self, body: OperatorBody, style: HandStyle, rng: np.random.Generator, clutch: bool):
        self.body, self.style, self.rng, self.clutch = body, style, rng, clutch
        start = body.neutral_wrist_m()
        self._stroke = _Stroke(0.0, 0.0, start, start, True)
        self._queue: deque[_Stroke] = deque()
        self._ready_at_s = 0.0
        self._effective_m = np.zeros(3)  # hand motion made while engaged, summed: what moves the gripper
        self._history: deque[tuple[float, np.ndarray]] = deque()
        self._last_wrist = start.copy()
        self.clutch_cycles = 0
        # The hand's turn away from its habitual orientation (rotation vector, operator frame), played as
        # minimum-jerk turns; a turn goes with the strokes, it does not wait for them.
        self._turn: tuple[float, float, np.ndarray, np.ndarray] = (0.0, 0.0, np.zeros(3), np.zeros(3))
        self._turn_history: deque[tuple[float, np.ndarray]] = deque()

    # -- playback -------------------------------------------------------------------------------------------
    def wrist_m(self, t_s: float) -> np.ndarray:
        """(3,) where the wrist is at ``t_s``; advances to queued strokes when one ends."""
        while t_s >= self._stroke.t0_s + self._stroke.duration_s and self._queue:
            nxt = self._queue.popleft()
            end = self._stroke.t0_s + self._stroke.duration_s  # strokes of a re-clutch follow each other
            self._stroke = _Stroke(end, nxt.duration_s, nxt.start_m, nxt.end_m, nxt.engaged)
        st = self._stroke
        s = 1.0 if st.duration_s <= 0 else (t_s - st.t0_s) / st.duration_s
        wrist = st.start_m + _min_jerk(s) * (st.end_m - st.start_m)
        if self.engaged(t_s):
            self._effective_m = self._effective_m + (wrist - self._last_wrist)
        self._last_wrist = wrist
        self._history.append((t_s, self._effective_m.copy()))
        while len(self._history) > 2 and self._history[1][0] < t_s - 2.0:
            self._history.popleft()
        self._turn_history.append((t_s, self.turn_rotvec(t_s)))
        while len(self._turn_history) > 2 and self._turn_history[1][0] < t_s - 2.0:
            self._turn_history.popleft()
        return wrist

    def turn_rotvec(self, t_s: float) -> np.ndarray:
        """(3,) the hand's turn at ``t_s`` (rotation vector, rad, operator frame)."""
        t0, duration, start, end = self._turn
        s = 1.0 if duration <= 0 else (t_s - t0) / duration
        return start + _min_jerk(s) * (end - start)

    def turned_at(self, t_s: float) -> np.ndarray:
        """(3,) the turn the hand had at ``t_s`` (the last two seconds are kept)."""
        if not self._turn_history:
            return np.zeros(3)
        then = self._turn_history[0][1]
        for t, turn in self._turn_history:
            if t > t_s:
                break
            then = turn
        return then

    def turn(self, t_s: float, delta_rotvec: np.ndarray) -> None:
        """Start turning the hand by ``servo_gain`` x ``delta_rotvec`` more, within the wrist's comfort."""
        st = self.style
        here = self.turn_rotvec(t_s)
        goal = here + st.servo_gain * np.asarray(delta_rotvec, dtype=np.float64)
        angle = float(np.linalg.norm(goal))
        if angle > st.max_turn_rad:
            goal = goal * (st.max_turn_rad / angle)
        duration = max(st.min_stroke_s, float(np.linalg.norm(goal - here)) / st.turn_speed_rad_s)
        self._turn = (t_s, duration, here, goal)
        self._ready_at_s = max(self._ready_at_s, t_s + duration + st.dwell_s)

    def engaged(self, t_s: float) -> bool:
        return self._stroke.engaged or not self.clutch

    def busy(self, t_s: float) -> bool:
        """Still moving, or in the pause before the next decision."""
        turn_end = self._turn[0] + self._turn[1]
        return bool(self._queue) or t_s < max(self._stroke.t0_s + self._stroke.duration_s, self._ready_at_s, turn_end)

    def interruptible(self, t_s: float) -> bool:
        """A stroke may be abandoned for a new one, except in the middle of a re-clutch."""
        return not self._queue and self._stroke.engaged

    def effective_at_m(self, t_s: float) -> np.ndarray:
        """(3,) the engaged hand motion summed up to ``t_s`` (the last two seconds are kept)."""
        then = self._history[0][1]
        for t, effective in self._history:
            if t > t_s:
                break
            then = effective
        return then

    def moved_since_m(self, t_s: float) -> np.ndarray:
        """(3,) engaged hand motion from ``t_s`` until now (what the forward model turns into gripper motion)."""
        return self._effective_m - self.effective_at_m(t_s)

    # -- planning -------------------------------------------------------------------------------------------
    def correct(self, t_s: float, hand_delta_m: np.ndarray) -> None:
        """Plan a stroke of ``servo_gain`` x ``hand_delta_m`` (operator frame), with signal-dependent noise."""
        st = self.style
        here = self._last_wrist.copy()
        wanted = st.servo_gain * np.asarray(hand_delta_m, dtype=np.float64)
        length = float(np.linalg.norm(wanted))
        wanted = wanted + self.rng.normal(0.0, st.motor_noise * length + st.motor_noise_floor_m, 3)
        if self.clutch:
            fraction = self._room_along(t_s, here, wanted)
            if fraction * length < min(0.02, 0.5 * length):  # no room left this way: re-clutch
                self._reclutch(t_s, here, wanted)
                return
            goal = self.body.reachable(t_s, here + fraction * wanted)
        else:
            goal = self.body.reachable(t_s, here + wanted)
        goal = self._near_body(goal)
        self._play(t_s, here, goal, engaged=True)

    def hold(self, t_s: float, wait_s: float) -> None:
        """Keep the hand still for ``wait_s`` (fingers closing, box settling)."""
        self._ready_at_s = max(self._ready_at_s, t_s + wait_s)

    def _play(self, t_s: float, start: np.ndarray, goal: np.ndarray, engaged: bool) -> None:
        duration = max(self.style.min_stroke_s, float(np.linalg.norm(goal - start)) / self.style.speed_m_s)
        self._stroke = _Stroke(t_s, duration, start, goal, engaged)
        self._ready_at_s = t_s + duration + self.style.dwell_s

    def _near_body(self, wrist_m: np.ndarray) -> np.ndarray:
        """Keep the hand within ``workspace_radius_m`` of the neutral pose: nobody works with the hand behind
        the back or across the other shoulder, whatever the gripper does."""
        neutral = self.body.neutral_wrist_m()
        offset = wrist_m - neutral
        distance = float(np.linalg.norm(offset))
        limit = self.style.workspace_radius_m
        return wrist_m if distance <= limit else neutral + offset * (limit / distance)

    def _room_along(self, t_s: float, here: np.ndarray, wanted: np.ndarray) -> float:
        """The largest s in [0, 1] with ``here + s * wanted`` inside the comfortable reach (0 if already outside
        and moving outward); a clutching person stops a stroke at the edge instead of bending it."""
        rel = here - self.body.shoulder_m(t_s)
        limit = self.style.comfort_reach * self.body.body.reach_m
        a, b, c = float(wanted @ wanted), 2.0 * float(rel @ wanted), float(rel @ rel) - limit**2
        if a < 1e-12 or (c <= 0 and a + b + c <= 0):
            return 1.0  # the whole stroke stays inside
        if c > 0:  # already outside: allow strokes that come back in
            return 1.0 if a + b + c <= c else 0.0
        return float(min(1.0, (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)))

    def _reclutch(self, t_s: float, here: np.ndarray, wanted: np.ndarray) -> None:
        """Release, bring the hand back so there is room along ``wanted``, engage again (the stroke follows)."""
        self.clutch_cycles += 1
        direction = wanted / max(float(np.linalg.norm(wanted)), 1e-9)
        shoulder, reach = self.body.shoulder_m(t_s), self.body.body.reach_m
        toward_neutral = self.body.neutral_wrist_m() - self.body.body.shoulder_m(self.body.side)
        centre = shoulder + 0.6 * reach * toward_neutral / np.linalg.norm(toward_neutral)
        home = self.body.reachable(t_s, centre - 0.25 * reach * direction)
        back = max(self.style.min_stroke_s, float(np.linalg.norm(home - here)) / self.style.speed_m_s)
        release_s = 0.15  # the squeeze lets go and grabs again
        self._stroke = _Stroke(t_s, release_s, here, here, False)
        self._queue.append(_Stroke(t_s + release_s, back, here, home, False))
        self._queue.append(_Stroke(t_s + release_s + back, release_s, home, home, False))
        self._ready_at_s = t_s + 2 * release_s + back + self.style.dwell_s
        self._queue.append(_Stroke(self._ready_at_s - self.style.dwell_s, 0.0, home, home, True))


def predicted_error(goal_m: np.ndarray, seen_m: np.ndarray, expected_motion_m: np.ndarray) -> np.ndarray:
    """Goal minus where the watched point should be now: seen late, plus the motion expected since."""
    return np.asarray(goal_m) - (np.asarray(seen_m) + np.asarray(expected_motion_m))
