"""Simulated teleoperators: a synthetic person who does the pick-and-place through the whole pipeline.

Each tick the person *sees* the scene (gripper tip and box, world frame) a visual-motor delay late and a
little imprecisely, decides what they want (:mod:`~teleop_studio.trials.operator_policy`), moves the hand
in minimum-jerk corrective strokes and turns the hand toward an upright gripper, both through mental models
adapted from what they see (:mod:`~teleop_studio.trials.hand_motion`, :mod:`~teleop_studio.trials.mental_model`),
and the tracker reports their body (:mod:`~teleop_studio.trials.operator_body`) as an
:class:`~teleop_studio.types.OperatorFrame`. That frame goes through the safety gate and the retargeter like a
headset's; the operator never commands joints.

Operators differ in body (drawn like the synthetic demonstrators') and in style (speed, delay, gain,
precision, patience). Their parameters are plausible human values, fixed before any trial was run;
they are not tuned to any result.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from teleop_studio.data import synthetic_humans as humans
from teleop_studio.errors import TeleopError
from teleop_studio.trials.hand_motion import HandController, HandStyle, predicted_error
from teleop_studio.trials.mental_model import TURN_MODEL, MentalModel, MentalModelStyle, matrix_from_rotvec
from teleop_studio.trials.operator_body import OperatorBody, draw_tracks
from teleop_studio.trials.operator_policy import Intent, Percept, PolicyStyle, TaskGeometry, TaskPolicy
from teleop_studio.types import OperatorFrame

_PERCEPTION_CORR_S = 0.3
_STILL_WINDOW_S = 0.2
_NEAR_BOX_M, _NEAR_BOX_STROKE_M = 0.12, 0.04
_TURN_TOLERANCE_RAD = np.radians(3.0)  # smaller orientation errors are not worth a turn of the hand


_MAX_SETTLE_WAIT_S = 0.8  # a robot that never settles (jitter) is not waited for longer than this
# Doing a precise task one fixates the gripper: the head sways far less than while the demonstrators moved
# the hand around at random (the head's position enters every head-relative input, so this matters).
FOCUSED = humans.MotionStyle(head_yaw_rad=0.06, head_pitch_rad=0.04)


class OperatorConfigError(TeleopError, ValueError):
    """A simulated operator was asked for with impossible settings."""


@dataclass(frozen=True)
class OperatorStyle:
    """How one person perceives and acts."""

    visual_delay_s: float = 0.2  # they see the robot as it was this long ago
    perception_noise_m: float = 0.002  # std of where they judge a point to be, per look (depth: 1.5x)
    wrist_wobble_scale: float = 0.3  # the moving hand's slow wrist wobble, relative to the elbow habit's
    motion: humans.MotionStyle = field(default_factory=lambda: FOCUSED)
    hand: HandStyle = field(default_factory=HandStyle)
    model: MentalModelStyle = field(default_factory=MentalModelStyle)
    task: PolicyStyle = field(default_factory=PolicyStyle)

    def __post_init__(self) -> None:
        if not 0.05 <= self.visual_delay_s <= 0.5:
            raise OperatorConfigError(f"visual_delay_s={self.visual_delay_s!r}: humans are 0.05..0.5 s")
        if not 0.0 <= self.perception_noise_m <= 0.02:
            raise OperatorConfigError(f"perception_noise_m={self.perception_noise_m!r}: use 0..0.02 m")
        if not 0.1 <= self.hand.servo_gain <= 1.5 or not 0.05 <= self.hand.speed_m_s <= 2.0:
            raise OperatorConfigError(
                f"servo_gain={self.hand.servo_gain!r}, speed_m_s={self.hand.speed_m_s!r}: "
                "use a gain in 0.1..1.5 and a hand speed in 0.05..2 m/s"
            )


# Two archetypes from the range of healthy adults' visuomotor behaviour: a careful, slower person with a
# longer delay and tight tolerances, and a brisk one who moves fast, corrects more per stroke, accepts
# more error and gives up sooner. Operators beyond the second are drawn between them.
CAREFUL = OperatorStyle(
    visual_delay_s=0.22,
    perception_noise_m=0.0015,
    hand=HandStyle(speed_m_s=0.22, min_stroke_s=0.35, dwell_s=0.2, servo_gain=0.8, motor_noise=0.05),
    model=MentalModelStyle(adaptation_rate=0.3),
    task=PolicyStyle(align_tolerance_m=0.005, grasp_tolerance_m=0.007, max_attempts=6, patience_s=25.0),
)
BRISK = OperatorStyle(
    visual_delay_s=0.18,
    perception_noise_m=0.0025,
    hand=HandStyle(speed_m_s=0.40, min_stroke_s=0.28, dwell_s=0.12, servo_gain=0.95, motor_noise=0.08),
    model=MentalModelStyle(adaptation_rate=0.5),
    task=PolicyStyle(align_tolerance_m=0.008, grasp_tolerance_m=0.010, max_attempts=4, patience_s=15.0),
)


def _between(a: OperatorStyle, b: OperatorStyle, u: float) -> OperatorStyle:
    def mix(x: float, y: float) -> float:
        return (1 - u) * x + u * y

    ha, hb, ta, tb = a.hand, b.hand, a.task, b.task
    return OperatorStyle(
        visual_delay_s=mix(a.visual_delay_s, b.visual_delay_s),
        perception_noise_m=mix(a.perception_noise_m, b.perception_noise_m),
        hand=HandStyle(
            speed_m_s=mix(ha.speed_m_s, hb.speed_m_s),
            min_stroke_s=mix(ha.min_stroke_s, hb.min_stroke_s),
            dwell_s=mix(ha.dwell_s, hb.dwell_s),
            servo_gain=mix(ha.servo_gain, hb.servo_gain),
            motor_noise=mix(ha.motor_noise, hb.motor_noise),
        ),
        model=MentalModelStyle(adaptation_rate=mix(a.model.adaptation_rate, b.model.adaptation_rate)),
        task=PolicyStyle(
            align_tolerance_m=mix(ta.align_tolerance_m, tb.align_tolerance_m),
            grasp_tolerance_m=mix(ta.grasp_tolerance_m, tb.grasp_tolerance_m),
            max_attempts=int(round(mix(ta.max_attempts, tb.max_attempts))),
            patience_s=mix(ta.patience_s, tb.patience_s),
        ),
    )


@dataclass(frozen=True)
class OperatorProfile:
    """One simulated person: a body like the demonstrators', their elbow habit and their style."""

    name: str
    index: int
    body: humans.BodyModel
    habit: humans.ElbowHabit
    style: OperatorStyle


def make_operators(n: int, seed: int = 0) -> tuple[OperatorProfile, ...]:
    """``n`` distinct operators; operator i depends only on (seed, i). 0 is careful, 1 brisk, others between."""
    if not 1 <= n <= 100:
        raise OperatorConfigError(f"n={n!r} operators: ask for 1..100")
    profiles = []
    for i in range(n):
        rng = np.random.default_rng([seed, 0x0BE7, i])
        body, habit = humans.sample_body(rng), humans.sample_elbow_habit(rng)
        style = CAREFUL if i == 0 else BRISK if i == 1 else _between(CAREFUL, BRISK, float(rng.uniform()))
        kind = "careful" if i == 0 else "brisk" if i == 1 else "mixed"
        profiles.append(OperatorProfile(f"operator_{i}_{kind}", i, body, habit, style))
    return tuple(profiles)


@dataclass(frozen=True)
class SceneView:
    """What is visible at one instant (world frame, metres): the gripper tip and the box centre."""

    t_s: float  # trial time
    tip_m: np.ndarray  # (3,)
    box_m: np.ndarray  # (3,)
    box_tilt_deg: float = 0.0
    R_tip: np.ndarray | None = None  # (3, 3) the gripper's orientation; None: not watched


class SimulatedOperator:
    """One operator doing one trial. Call ``see`` after every physics update and ``act`` before every tick."""

    def __init__(
        self,
        profile: OperatorProfile,
        geometry: TaskGeometry,
        seed: int,
        *,
        clutch: bool,
        duration_s: float = 65.0,
        rate_hz: float = 120.0,
        side: humans.Side = "right",
        robot_origin_xy_m: tuple[float, float] = (0.0, 0.0),
    ):
        self.profile = profile
        style = profile.style
        self.rng = np.random.default_rng([seed, profile.index, 0x5EE])
        tracks = draw_tracks(self.rng, profile.habit, duration_s, rate_hz, style.wrist_wobble_scale, style.motion)
        self.body = OperatorBody(profile.body, profile.habit, tracks, side, style.motion)
        self.hand = HandController(self.body, style.hand, self.rng, clutch)
        self.policy = TaskPolicy(geometry, style.task)
        self.model = MentalModel(style.model)
        self.turn_model = MentalModel(TURN_MODEL)  # turning the hand -> turning the gripper, learned alike
        # With a clutched IK, the controller's rotation turns the gripper: the person keeps the hand level, as
        # at the start. With an absolute map the hand goes with the forearm, as in the demonstrations.
        self._R_hold = self.body.neutral_hand_rotation() if clutch else None
        self._views: deque[SceneView] = deque()
        # Misjudging where a point is persists for a while (one does not re-see it independently every 8 ms).
        sigma = style.perception_noise_m * np.array([1.5, 1.0, 1.0, 1.5, 1.0, 1.0])  # depth (x) is judged worst
        n = int(duration_s * rate_hz) + 1
        self._perception_noise = sigma * humans.smooth_noise(self.rng, n, 6, rate_hz, _PERCEPTION_CORR_S)
        self._noise_rate_hz = rate_hz
        self._trigger = 0.0
        self._intent: Intent | None = None
        self._origin_xy = robot_origin_xy_m
        self._sequence = 0
        self._waiting_since_s = 0.0
        self._stroke_began_still = False
        self.gave_up: str | None = None

    @property
    def phase(self) -> str:
        return self.policy.phase

    def see(self, view: SceneView) -> None:
        """Take in the true scene now; the person will perceive it ``visual_delay_s`` later."""
        self._views.append(view)
        horizon = view.t_s - self.profile.style.visual_delay_s - 1.0
        while len(self._views) > 2 and self._views[1].t_s < horizon:
            self._views.popleft()

    def act(self, t_s: float, trial_t_s: float) -> OperatorFrame:
        """The operator's frame at loop time ``t_s`` (``trial_t_s`` since the trial's start)."""
        wrist = self.hand.wrist_m(trial_t_s)
        if self.gave_up is None:
            seen = self._look(trial_t_s)
            if seen is not None:
                self._decide(trial_t_s, seen)
        squeeze = 1.0 if self.hand.engaged(trial_t_s) else 0.0
        self._sequence += 1
        bearing = None
        if self._intent is not None:
            goal = self._intent.goal_m
            bearing = math.atan2(goal[1] - self._origin_xy[1], goal[0] - self._origin_xy[0])
        return self.body.frame(
            t_s,
            self._sequence,
            wrist,
            squeeze,
            self._trigger,
            look_bearing_rad=bearing,
            trial_t_s=trial_t_s,
            R_hand_hold=self._R_hold,
            R_hand_turn=matrix_from_rotvec(self.hand.turn_rotvec(trial_t_s)),
        )

    def _decide(self, t_s: float, seen: Percept) -> None:
        """Watch every tick; move when the last stroke is done, or at once when the plan changes (a person
        aborts a movement ~one visual delay after seeing that it is wrong)."""
        previous = self._intent
        intent = self.policy.decide(t_s, seen, settled=not self.hand.busy(t_s))
        self._intent = intent
        self._trigger = intent.trigger
        if intent.gave_up is not None:
            self.gave_up = intent.gave_up
            return
        replanned = previous is not None and previous.phase != intent.phase
        if self.hand.busy(t_s) and not (replanned and self.hand.interruptible(t_s)):
            return
        if intent.hold_still:
            self.hand.hold(t_s, 0.05)
            return
        still = self._gripper_seen_still(seen.t_s)
        if not still and t_s - self._waiting_since_s < _MAX_SETTLE_WAIT_S:  # let the robot catch up first
            self.hand.hold(t_s, 0.05)
            return
        self._waiting_since_s = t_s
        trusted = self._stroke_began_still
        self.model.observe(self.hand.effective_at_m(seen.t_s), seen.tip_m, trusted=trusted)
        self._stroke_began_still = still
        self._turn_upright(t_s, seen, trusted)
        watched = seen.tip_m if intent.watched == "tip" else seen.box_m
        expected = self.model.predict(self.hand.moved_since_m(seen.t_s))
        error = predicted_error(intent.goal_m, watched, expected)
        if float(np.linalg.norm(error)) > intent.tolerance_m:
            self.hand.correct(t_s, self.model.stroke_for(error, self._dare_m(seen, intent)))
        else:
            self.hand.hold(t_s, self.profile.style.hand.dwell_s)

    def _turn_upright(self, t_s: float, seen: Percept, trusted: bool) -> None:
        """Turn the hand to bring the gripper toward the grasping orientation they see it is off from."""
        seen_error = self.policy.turn_error(seen)  # (3,) world rotation vector
        if seen_error is None:
            return
        turned_then = self.hand.turned_at(seen.t_s)
        self.turn_model.observe(turned_then, -seen_error, trusted=trusted)
        error = seen_error - self.turn_model.predict(self.hand.turn_rotvec(t_s) - turned_then)
        if float(np.linalg.norm(error)) > _TURN_TOLERANCE_RAD:
            self.hand.turn(t_s, self.turn_model.stroke_for(error))

    def _dare_m(self, seen: Percept, intent: Intent) -> float | None:
        """Near the box and low, nobody makes long strokes (the box tips at a touch)."""
        near = float(np.hypot(*(seen.tip_m[:2] - seen.box_m[:2]))) < _NEAR_BOX_M
        low = seen.tip_m[2] < seen.box_m[2] + 0.15
        return _NEAR_BOX_STROKE_M if intent.watched == "tip" and near and low else None

    def _gripper_seen_still(self, t_view_s: float) -> bool:
        """Did the gripper (as seen at ``t_view_s``) move less than 1 cm over the 0.2 s before?"""
        now = then = None
        for v in self._views:
            if v.t_s <= t_view_s - _STILL_WINDOW_S:
                then = v
            if v.t_s <= t_view_s:
                now = v
        if now is None or then is None:
            return False
        return float(np.linalg.norm(now.tip_m - then.tip_m)) < 0.01

    def _look(self, t_s: float) -> Percept | None:
        """The newest view at least one visual delay old, with perception noise (views are in trial time)."""
        if not self._views:
            return None
        wanted = t_s - self.profile.style.visual_delay_s
        view = self._views[0]
        for v in self._views:
            if v.t_s > wanted + 1e-9:
                break
            view = v
        i = int(min(max(round(t_s * self._noise_rate_hz), 0), len(self._perception_noise) - 1))
        error = self._perception_noise[i]  # (6,) tip then box
        return Percept(
            t_s=view.t_s,
            tip_m=view.tip_m + error[:3],
            box_m=view.box_m + error[3:],
            box_tilt_deg=view.box_tilt_deg,
            R_tip=view.R_tip,
        )
