"""A simulated teleoperator's body: where the wrist is -> the headset and controller poses the tracker reports.

The same body model as the synthetic demonstrators (``teleop_studio.data.synthetic_humans``): the arm's
posture comes from the elbow-swivel habit, the grip pose from the forearm and a slow wrist wobble, the head
sways on the neck and turns partly toward what the person looks at, and the Lighthouse tracker adds its
jitter and rare glitches. The learned correspondence models are absolute maps from these poses, so the
operator must be built like the people they were trained on, starting from the same neutral pose.

All noise tracks are drawn once per trial from a seeded generator, so a trial is reproducible sample by
sample. Poses are in the operator frame (x forward, y left, z up, metres), quaternions wxyz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from teleop_studio.data import synthetic_humans as humans
from teleop_studio.geometry import matrix_from_quat_wxyz, quat_wxyz_from_matrix, rpy_to_matrix
from teleop_studio.types import ControllerInput, OperatorFrame, Pose

_SIDES: tuple[humans.Side, ...] = ("right", "left")
_IDLE_WOBBLE_SCALE = 0.3  # the resting hand's wrist wobble, relative to the habit (as in the demonstrations)
_WRIST_RANGE_RAD = np.radians([80.0, 60.0, 30.0])  # pronation/supination, flexion/extension, deviation


@dataclass(frozen=True)
class BodyTracks:
    """Per-trial noise, (n, k) each at ``rate_hz``; index i is time i / rate_hz after the trial starts."""

    rate_hz: float
    torso_m: np.ndarray  # (n, 3) sway of the whole upper body
    idle_drift_m: np.ndarray  # (n, 3) the resting hand's drift
    wrist_angles_rad: dict[humans.Side, np.ndarray]  # (n, 3) slow pronation/flexion/deviation per hand
    head_noise: np.ndarray  # (n, 3) unit-variance roll, pitch, yaw noise
    grip_noise: dict[humans.Side, np.ndarray]  # (n, 7) tracker error: position offset (3) + rotation quat (4)
    head_tracker_noise: np.ndarray  # (n, 7)

    def index(self, t_s: float) -> int:
        return int(min(max(round(t_s * self.rate_hz), 0), len(self.torso_m) - 1))


def draw_tracks(
    rng: np.random.Generator,
    habit: humans.ElbowHabit,
    duration_s: float,
    rate_hz: float,
    moving_wobble_scale: float,
    motion: humans.MotionStyle | None = None,
    noise: humans.TrackingNoise | None = None,
) -> BodyTracks:
    """Draw every noise track of one trial (the body's and the tracker's) from ``rng``."""
    motion = motion or humans.MotionStyle()
    noise = noise or humans.TrackingNoise()
    n = int(math.ceil(duration_s * rate_hz)) + 1
    zeros, identity = np.zeros((n, 3)), np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    wobble: dict[humans.Side, float] = {"right": moving_wobble_scale, "left": _IDLE_WOBBLE_SCALE}
    angles: dict[humans.Side, np.ndarray] = {}
    for side in _SIDES:
        a = wobble[side] * habit.wrist_wobble_rad * humans.smooth_noise(rng, n, 3, rate_hz, 2.5)
        angles[side] = a - a[:1]  # both hands start at the common neutral orientation
    head_noise = np.stack(
        [humans.smooth_noise(rng, n, 1, rate_hz, corr)[:, 0] for corr in (2.0, 3.0, 3.0)], axis=1
    )  # (n, 3)
    headset = humans.TrackingNoise(position_std_m=0.5 * noise.position_std_m, glitch_rate_hz=0.0)
    return BodyTracks(
        rate_hz=rate_hz,
        torso_m=motion.torso_sway_m * humans.smooth_noise(rng, n, 3, rate_hz, 4.0),
        idle_drift_m=motion.idle_hand_drift_m * humans.smooth_noise(rng, n, 3, rate_hz, 5.0),
        wrist_angles_rad=angles,
        head_noise=head_noise,
        grip_noise={side: humans.tracked(rng, zeros, identity, rate_hz, noise) for side in _SIDES},
        head_tracker_noise=humans.tracked(rng, zeros, identity, rate_hz, headset),
    )


def _with_tracker_noise(position_m: np.ndarray, R: np.ndarray, noise: np.ndarray) -> Pose:
    """True position (3,) and rotation (3, 3) -> the tracker's pose, with its offset and small rotation."""
    R_measured = R @ matrix_from_quat_wxyz(noise[3:])
    quat = quat_wxyz_from_matrix(R_measured)
    quat = quat if quat[0] >= 0 else -quat
    return Pose(position_m + noise[:3], quat / np.linalg.norm(quat))


class OperatorBody:
    """One person's body for one trial: ``frame(...)`` renders where the wrist is into an OperatorFrame."""

    def __init__(
        self,
        body: humans.BodyModel,
        habit: humans.ElbowHabit,
        tracks: BodyTracks,
        side: humans.Side = "right",
        motion: humans.MotionStyle | None = None,
    ):
        self.body, self.habit, self.tracks, self.side = body, habit, tracks, side
        self.motion = motion or humans.MotionStyle()
        self.idle_side: humans.Side = "left" if side == "right" else "right"
        self._idle_grip = self._resting_hand_track()

    def _resting_hand_track(self) -> tuple[np.ndarray, np.ndarray]:
        """The resting hand's grip position (n, 3) and rotation (n, 3, 3) for the whole trial, in one batch:
        it depends on the noise tracks only."""
        side, t = self.idle_side, self.tracks
        shoulder = self.body.shoulder_m(side) + t.torso_m  # (n, 3)
        wrist = self.neutral_wrist_m(side) + t.torso_m + t.idle_drift_m
        posture = humans.arm_posture(self.body, self.habit, side, shoulder, wrist, t.wrist_angles_rad[side])
        return posture.wrist_m + self.body.grip_offset_m * posture.R_hand[:, :, 0], posture.R_hand

    def neutral_wrist_m(self, side: humans.Side | None = None) -> np.ndarray:
        """(3,) the demonstrators' common start for a hand, with the body standing still."""
        s = self.side if side is None else side
        return humans.neutral_wrist_m(self.body, s, self.body.shoulder_m(s))

    def shoulder_m(self, t_s: float, side: humans.Side | None = None) -> np.ndarray:
        s = self.side if side is None else side
        return self.body.shoulder_m(s) + self.tracks.torso_m[self.tracks.index(t_s)]

    def reachable(self, t_s: float, wrist_m: np.ndarray) -> np.ndarray:
        """The wrist position the arm can actually take (radially clamped to 35-95 % of the reach)."""
        shoulder = self.shoulder_m(t_s)
        return humans.clamp_to_reach(self.body, shoulder[None], np.asarray(wrist_m)[None])[0]

    def frame(
        self,
        t_s: float,
        sequence: int,
        wrist_m: np.ndarray,
        squeeze: float,
        trigger: float,
        look_bearing_rad: float | None = None,
        trial_t_s: float | None = None,
        R_hand_hold: np.ndarray | None = None,
        R_hand_turn: np.ndarray | None = None,
    ) -> OperatorFrame:
        """The tracker's view of the body at loop time ``t_s``; noise is indexed by ``trial_t_s`` (default t_s).

        ``wrist_m`` (3,) is where the moving hand's wrist is meant to be (torso sway is added half, as in the
        demonstrations); ``look_bearing_rad`` is the direction (yaw, operator frame) of what the person looks at,
        their own hand if None. ``R_hand_hold`` (3, 3): the moving hand keeps this orientation in space (the wrist
        compensates the forearm, within its range) instead of going with the forearm as the demonstrators did.
        ``R_hand_turn`` (3, 3): a deliberate turn of the hand (operator frame) on top of either, e.g. to tilt
        the gripper upright.
        """
        tt = t_s if trial_t_s is None else trial_t_s
        i = self.tracks.index(tt)
        torso = self.tracks.torso_m[i]
        wrist = np.asarray(wrist_m, dtype=np.float64) + 0.5 * torso
        shoulder = self.body.shoulder_m(self.side) + torso
        bare = humans.arm_posture(self.body, self.habit, self.side, shoulder[None], wrist[None], np.zeros((1, 3)))
        R_forearm = bare.R_hand[0]  # the hand frame before the wrist turns
        angles = self.tracks.wrist_angles_rad[self.side][i]
        if R_hand_hold is not None:
            held = R_hand_hold if R_hand_turn is None else R_hand_turn @ R_hand_hold
            angles = angles + self._wrist_holding(R_forearm, held)
        elif R_hand_turn is not None:
            angles = self._wrist_holding(R_forearm, R_hand_turn @ R_forearm @ rpy_to_matrix(angles))
        R_hand = R_forearm @ rpy_to_matrix(angles)  # as arm_posture composes them
        position = bare.wrist_m[0] + self.body.grip_offset_m * R_hand[:, 0]
        moving = ControllerInput(
            grip=_with_tracker_noise(position, R_hand, self.tracks.grip_noise[self.side][i]),
            trigger=float(trigger),
            squeeze=float(squeeze),
        )
        idle_position, idle_R = self._idle_grip[0][i], self._idle_grip[1][i]
        idle = ControllerInput(
            grip=_with_tracker_noise(idle_position, idle_R, self.tracks.grip_noise[self.idle_side][i]),
            trigger=0.0,
            squeeze=0.0,
        )
        hands = {self.side: moving, self.idle_side: idle}
        head = self._head(i, torso, bare.wrist_m[0], look_bearing_rad)
        return OperatorFrame(
            t_s=t_s, sequence=sequence, source="scripted", head=head, left=hands["left"], right=hands["right"]
        )

    def _wrist_holding(self, R_forearm: np.ndarray, R_hand: np.ndarray) -> np.ndarray:
        """(3,) wrist angles that turn the forearm's frame into ``R_hand``, within the wrist's range of motion."""
        R = R_forearm.T @ R_hand  # the rotation the wrist must make: Rz(yaw) Ry(pitch) Rx(roll)
        rpy = np.array(
            [math.atan2(R[2, 1], R[2, 2]), -math.asin(float(np.clip(R[2, 0], -1.0, 1.0))), math.atan2(R[1, 0], R[0, 0])]
        )
        return np.clip(rpy, -_WRIST_RANGE_RAD, _WRIST_RANGE_RAD)

    def neutral_hand_rotation(self) -> np.ndarray:
        """(3, 3) the moving hand's orientation at the common neutral pose."""
        shoulder = self.body.shoulder_m(self.side)
        wrist = self.neutral_wrist_m()
        return humans.arm_posture(
            self.body, self.habit, self.side, shoulder[None], wrist[None], np.zeros((1, 3))
        ).R_hand[0]

    def _head(self, i: int, torso_m: np.ndarray, hand_m: np.ndarray, bearing_rad: float | None) -> Pose:
        """The demonstrators' head model: eyes ahead of and above the neck, turned partly toward what is watched."""
        body, motion, noise = self.body, self.motion, self.tracks.head_noise[i]
        neck = np.array([body.stance_m[0], body.stance_m[1], body.shoulder_height_m + 0.08]) + torso_m
        eye_from_neck = np.array([body.eye_forward_m + 0.04, 0.0, body.eye_height_m - body.shoulder_height_m - 0.08])
        bearing = math.atan2(hand_m[1] - neck[1], hand_m[0] - neck[0]) if bearing_rad is None else bearing_rad
        rpy = np.array(
            [
                0.03 * noise[0],
                0.15 + motion.head_pitch_rad * noise[1],
                motion.gaze_follow * bearing + motion.head_yaw_rad * noise[2],
            ]
        )
        R_head = rpy_to_matrix(rpy)
        return _with_tracker_noise(neck + R_head @ eye_from_neck, R_head, self.tracks.head_tracker_noise[i])
