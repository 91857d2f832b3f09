"""Synthetic demonstrators: body, arm posture, hand and head motion, and the tracker's noise.

Everything is in the operator frame (x forward, y left, z up, metres, floor at z = 0, quaternions wxyz).
Anthropometric ratios follow the usual stature fractions (eye height ~0.936 H, shoulder ~0.818 H,
biacromial width ~0.23 H, upper arm ~0.186 H, forearm ~0.146 H), each perturbed per person so that
two people of the same height still differ.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.ndimage import gaussian_filter1d

from teleop_studio.geometry import quat_wxyz_from_matrix

Side = Literal["left", "right"]
_DOWN = np.array([0.0, 0.0, -1.0])


def outward(side: Side) -> float:
    """+1 for the left arm (outward is +y), -1 for the right."""
    return 1.0 if side == "left" else -1.0


@dataclass(frozen=True)
class BodyModel:
    """One standing demonstrator, facing +x from ``stance_m``; lengths in metres."""

    height_m: float
    eye_height_m: float
    shoulder_height_m: float
    shoulder_width_m: float  # between the two shoulder joint centres
    upper_arm_m: float  # shoulder to elbow
    forearm_m: float  # elbow to wrist
    grip_offset_m: float  # wrist centre to the controller's grip origin, along the hand
    eye_forward_m: float  # eyes ahead of the shoulder line
    stance_m: tuple[float, float]  # where the person stands in the tracking space (x, y)

    @property
    def reach_m(self) -> float:
        return self.upper_arm_m + self.forearm_m

    def shoulder_m(self, side: Side) -> np.ndarray:
        """(3,) shoulder joint centre while standing still."""
        return np.array(
            [self.stance_m[0], self.stance_m[1] + outward(side) * self.shoulder_width_m / 2, self.shoulder_height_m]
        )

    def shoulder_from_head_m(self, side: Side) -> np.ndarray:
        """(3,) shoulder relative to the eyes with the head upright: behind, to the side and below."""
        return np.array(
            [-self.eye_forward_m, outward(side) * self.shoulder_width_m / 2, self.shoulder_height_m - self.eye_height_m]
        )


def sample_body(rng: np.random.Generator) -> BodyModel:
    """A plausible adult: stature from a two-sex mixture, every segment ratio jittered by ~3 %."""
    female = rng.random() < 0.5
    height = float(np.clip(rng.normal(1.62 if female else 1.76, 0.065 if female else 0.07), 1.45, 2.0))

    def jitter(ratio: float) -> float:
        return ratio * height * float(rng.normal(1.0, 0.03))

    return BodyModel(
        height_m=height,
        eye_height_m=jitter(0.936),
        shoulder_height_m=jitter(0.818),
        shoulder_width_m=jitter(0.23) - 0.06,  # joint centres sit inside the bony biacromial breadth
        upper_arm_m=jitter(0.186),
        forearm_m=jitter(0.146),
        grip_offset_m=jitter(0.045),
        eye_forward_m=jitter(0.05),
        stance_m=(float(rng.uniform(-0.2, 0.2)), float(rng.uniform(-0.2, 0.2))),
    )


@dataclass(frozen=True)
class ElbowHabit:
    """Swivel angle of the elbow about the shoulder-wrist axis (0 = lowest point; > 0 = outward)."""

    bias_rad: float  # how far out this person carries the elbow at rest
    raise_gain_rad: float  # extra outward swivel as the hand rises above the chest
    cross_gain_rad: float  # extra outward swivel as the hand crosses the body midline
    wrist_wobble_rad: float  # std of the slow wrist flexion/deviation/pronation

    def swivel_rad(self, side: Side, shoulder_m: np.ndarray, wrist_m: np.ndarray) -> np.ndarray:
        """(T, 3) shoulder, (T, 3) wrist -> (T,) swivel; a smooth non-linear function of the hand's place."""
        rel = wrist_m - shoulder_m  # (T, 3)
        rise = 0.5 * (1.0 + np.tanh((rel[:, 2] + 0.1) / 0.15))  # (T,) 0 below the chest .. 1 above it
        cross = np.clip(-outward(side) * rel[:, 1], 0.0, None) / 0.3  # (T,) inward reach across the body
        return self.bias_rad + self.raise_gain_rad * rise + self.cross_gain_rad * cross**1.5


def sample_elbow_habit(rng: np.random.Generator) -> ElbowHabit:
    return ElbowHabit(
        bias_rad=float(np.clip(rng.normal(0.3, 0.15), -0.1, 0.8)),
        raise_gain_rad=float(rng.uniform(0.3, 0.9)),
        cross_gain_rad=float(rng.uniform(0.2, 0.7)),
        wrist_wobble_rad=float(rng.uniform(0.15, 0.35)),
    )


@dataclass(frozen=True)
class ArmPosture:
    """A track of one arm's joint centres, (T, 3) each, and the hand (grip) orientation (T, 3, 3)."""

    shoulder_m: np.ndarray
    elbow_m: np.ndarray
    wrist_m: np.ndarray
    R_hand: np.ndarray  # columns: pointing direction (x), left (y), up (z) of the grip when neutral

    @property
    def upper_arm_dir(self) -> np.ndarray:
        return _unit(self.elbow_m - self.shoulder_m)  # (T, 3)

    @property
    def forearm_dir(self) -> np.ndarray:
        return _unit(self.wrist_m - self.elbow_m)  # (T, 3)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def clamp_to_reach(body: BodyModel, shoulder_m: np.ndarray, wrist_m: np.ndarray) -> np.ndarray:
    """Move wrists radially so the shoulder-wrist distance stays between 35 % and 95 % of the reach."""
    rel = wrist_m - shoulder_m
    dist = np.linalg.norm(rel, axis=-1, keepdims=True)
    return shoulder_m + rel / dist * np.clip(dist, 0.35 * body.reach_m, 0.95 * body.reach_m)


def elbow_position(
    body: BodyModel, habit: ElbowHabit, side: Side, shoulder_m: np.ndarray, wrist_m: np.ndarray
) -> np.ndarray:
    """Two-link arm: the elbow lies on a circle about the shoulder-wrist axis, placed by the swivel angle."""
    assert shoulder_m.shape == wrist_m.shape and wrist_m.shape[-1] == 3, (shoulder_m.shape, wrist_m.shape)
    l1, l2 = body.upper_arm_m, body.forearm_m
    axis = wrist_m - shoulder_m  # (T, 3)
    d = np.linalg.norm(axis, axis=-1, keepdims=True)  # (T, 1)
    n = axis / d
    along = (l1**2 - l2**2 + d**2) / (2 * d)  # (T, 1) shoulder to circle centre
    radius = np.sqrt(np.clip(l1**2 - along**2, 0.0, None))  # (T, 1)
    a = _unit(_DOWN - (n @ _DOWN)[:, None] * n)  # (T, 3) lowest direction on the circle
    out = np.array([0.0, outward(side), 0.0])
    b = out - (n @ out)[:, None] * n - np.sum(out * a, axis=-1, keepdims=True) * a
    b = _unit(b)  # (T, 3) outward direction on the circle
    phi = habit.swivel_rad(side, shoulder_m, wrist_m)[:, None]  # (T, 1)
    return shoulder_m + along * n + radius * (np.cos(phi) * a + np.sin(phi) * b)  # (T, 3)


def _rotation_rpy(angles: np.ndarray) -> np.ndarray:
    """(T, 3) roll (x), pitch (y), yaw (z) -> (T, 3, 3) R = Rz Ry Rx."""
    cr, sr = np.cos(angles[:, 0]), np.sin(angles[:, 0])
    cp, sp = np.cos(angles[:, 1]), np.sin(angles[:, 1])
    cy, sy = np.cos(angles[:, 2]), np.sin(angles[:, 2])
    R = np.empty((len(angles), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[:, 2, 0], R[:, 2, 1], R[:, 2, 2] = -sp, cp * sr, cp * cr
    return R


def arm_posture(
    body: BodyModel,
    habit: ElbowHabit,
    side: Side,
    shoulder_m: np.ndarray,
    wrist_m: np.ndarray,
    wrist_angles_rad: np.ndarray,
) -> ArmPosture:
    """Hand place -> whole arm: elbow by the swivel model, the hand frame from the forearm and elbow plane.

    The hand's frame is the forearm's (x along it, y normal to the elbow's bending plane), turned by the
    slow wrist angles ``wrist_angles_rad`` (T, 3) (pronation, flexion, deviation).
    """
    wrist_m = clamp_to_reach(body, shoulder_m, wrist_m)
    elbow = elbow_position(body, habit, side, shoulder_m, wrist_m)
    upper, fore = _unit(elbow - shoulder_m), _unit(wrist_m - elbow)
    y = _unit(np.cross(fore, upper))  # (T, 3) left when the forearm points forward and the upper arm hangs
    z = np.cross(fore, y)
    R_forearm = np.stack([fore, y, z], axis=-1)  # (T, 3, 3)
    R_hand = R_forearm @ _rotation_rpy(wrist_angles_rad)
    return ArmPosture(shoulder_m=shoulder_m, elbow_m=elbow, wrist_m=wrist_m, R_hand=R_hand)


def neutral_wrist_m(body: BodyModel, side: Side, shoulder_m: np.ndarray) -> np.ndarray:
    """The common start: upper arm hanging slightly forward, elbow bent ~90 deg, forearm forward and level."""
    upper = _unit(np.array([1.0, 0.0, -1.0]))
    fore = _unit(np.array([1.0, -outward(side) * 0.15, 0.1]))
    return shoulder_m + body.upper_arm_m * upper + body.forearm_m * fore


def grip_pose(posture: ArmPosture, body: BodyModel) -> tuple[np.ndarray, np.ndarray]:
    """Controller grip position (T, 3) and quaternion wxyz (T, 4): a little past the wrist, along the hand."""
    position = posture.wrist_m + body.grip_offset_m * posture.R_hand[:, :, 0]
    return position, quat_wxyz_from_matrix(posture.R_hand)


def smooth_noise(rng: np.random.Generator, n: int, dims: int, rate_hz: float, corr_time_s: float) -> np.ndarray:
    """(n, dims) Gaussian-filtered white noise with unit standard deviation, correlation time ``corr_time_s``."""
    sigma = max(corr_time_s * rate_hz, 1e-3)
    pad = int(4 * sigma) + 1
    white = rng.standard_normal((n + 2 * pad, dims))
    smooth = gaussian_filter1d(white, sigma, axis=0, mode="nearest")[pad : pad + n]
    return smooth * np.sqrt(2 * np.sqrt(np.pi) * sigma)  # undo the filter's variance reduction


def minimum_jerk_path(waypoints_m: np.ndarray, durations_s: np.ndarray, rate_hz: float) -> np.ndarray:
    """Point-to-point minimum-jerk segments through (K, 3) waypoints, (K-1,) durations -> (T, 3)."""
    assert waypoints_m.ndim == 2 and len(durations_s) == len(waypoints_m) - 1, (waypoints_m.shape, durations_s.shape)
    pieces = []
    for start, end, duration in zip(waypoints_m[:-1], waypoints_m[1:], durations_s):
        tau = np.arange(max(int(round(duration * rate_hz)), 1)) / (duration * rate_hz)  # (n,) in [0, 1)
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        pieces.append(start + s[:, None] * (end - start))
    pieces.append(waypoints_m[-1:])
    return np.concatenate(pieces)


def random_hand_waypoints(
    rng: np.random.Generator, body: BodyModel, side: Side, start_m: np.ndarray, shoulder_m: np.ndarray, n: int
) -> np.ndarray:
    """(n + 1, 3) wrist targets in front of the person within reach, starting at ``start_m``; mostly below the
    shoulder, where the robot's table tasks are (a demonstration that never goes there cannot teach them)."""
    reach = body.reach_m
    points = [start_m]
    while len(points) <= n:
        rel = np.array(
            [
                rng.uniform(0.1, 0.95) * reach,
                outward(side) * rng.uniform(-0.45, 0.55) * reach,
                rng.uniform(-0.75, 0.4) * reach,  # down to table height: the tasks happen there
            ]
        )
        if 0.4 * reach < np.linalg.norm(rel) < 0.92 * reach:
            points.append(shoulder_m + rel)
    return np.stack(points)


@dataclass(frozen=True)
class MotionStyle:
    """How the demonstrator moves: hand speed and pauses, head sway and gaze."""

    hand_speed_m_s: tuple[float, float] = (0.08, 0.22)  # "slowly", per segment
    pause_s: tuple[float, float] = (0.0, 1.0)
    settle_s: float = 2.0  # still at the neutral pose before moving
    idle_hand_drift_m: float = 0.015
    torso_sway_m: float = 0.008
    head_yaw_rad: float = 0.25
    head_pitch_rad: float = 0.12
    gaze_follow: float = 0.5  # fraction of the moving hand's bearing the head turns toward


def moving_hand_path(
    rng: np.random.Generator,
    body: BodyModel,
    side: Side,
    shoulder_m: np.ndarray,
    n_samples: int,
    rate_hz: float,
    style: MotionStyle,
) -> np.ndarray:
    """(n_samples, 3) wrist path: settle at neutral, then minimum-jerk moves between random targets."""
    start = neutral_wrist_m(body, side, shoulder_m)
    segments: list[np.ndarray] = [np.repeat(start[None], int(style.settle_s * rate_hz), axis=0)]
    total = len(segments[0])
    here = start
    while total < n_samples:
        target = random_hand_waypoints(rng, body, side, here, shoulder_m, 1)[1]
        duration = max(np.linalg.norm(target - here) / rng.uniform(*style.hand_speed_m_s), 1.0)
        move = minimum_jerk_path(np.stack([here, target]), np.array([duration]), rate_hz)
        hold = np.repeat(target[None], int(rng.uniform(*style.pause_s) * rate_hz), axis=0)
        segments += [move, hold]
        total += len(move) + len(hold)
        here = target
    return np.concatenate(segments)[:n_samples]


def head_pose(
    rng: np.random.Generator,
    body: BodyModel,
    torso_offset_m: np.ndarray,
    moving_wrist_m: np.ndarray,
    rate_hz: float,
    style: MotionStyle,
) -> tuple[np.ndarray, np.ndarray]:
    """Headset position (T, 3) and quaternion wxyz (T, 4): the head turns on the neck, partly toward the hand."""
    n = len(moving_wrist_m)
    neck = np.array([body.stance_m[0], body.stance_m[1], body.shoulder_height_m + 0.08]) + torso_offset_m  # (T, 3)
    eye_from_neck = np.array([body.eye_forward_m + 0.04, 0.0, body.eye_height_m - body.shoulder_height_m - 0.08])
    bearing = np.arctan2(moving_wrist_m[:, 1] - neck[:, 1], moving_wrist_m[:, 0] - neck[:, 0])  # (T,)
    angles = np.zeros((n, 3))
    angles[:, 0] = 0.03 * smooth_noise(rng, n, 1, rate_hz, 2.0)[:, 0]
    angles[:, 1] = 0.15 + style.head_pitch_rad * smooth_noise(rng, n, 1, rate_hz, 3.0)[:, 0]  # looking down a bit
    angles[:, 2] = style.gaze_follow * bearing + style.head_yaw_rad * smooth_noise(rng, n, 1, rate_hz, 3.0)[:, 0]
    R_head = _rotation_rpy(angles)  # (T, 3, 3)
    position = neck + R_head @ eye_from_neck  # (T, 3)
    return position, quat_wxyz_from_matrix(R_head)


@dataclass(frozen=True)
class TrackingNoise:
    """Lighthouse tracking errors: white jitter and rare jumps of several centimetres for a few samples."""

    position_std_m: float = 0.001
    angle_std_rad: float = 0.003
    glitch_rate_hz: float = 1 / 30
    glitch_size_m: tuple[float, float] = (0.03, 0.10)
    glitch_samples: tuple[int, int] = (2, 6)


def tracked(
    rng: np.random.Generator, position_m: np.ndarray, quat_wxyz: np.ndarray, rate_hz: float, noise: TrackingNoise
) -> np.ndarray:
    """True (T, 3) position and (T, 4) quaternion -> measured (T, 7) pose [x, y, z, qw, qx, qy, qz]."""
    n = len(position_m)
    pos = position_m + noise.position_std_m * rng.standard_normal((n, 3))
    for start in np.flatnonzero(rng.random(n) < noise.glitch_rate_hz / rate_hz):
        direction = _unit(rng.standard_normal(3))
        length = int(rng.integers(noise.glitch_samples[0], noise.glitch_samples[1] + 1))
        pos[start : start + length] += rng.uniform(*noise.glitch_size_m) * direction
    half = 0.5 * noise.angle_std_rad * rng.standard_normal((n, 3))
    dq = np.concatenate([np.ones((n, 1)), half], axis=1)
    dq /= np.linalg.norm(dq, axis=1, keepdims=True)
    quat = _quat_multiply(quat_wxyz, dq)
    quat *= np.where(quat[:, :1] < 0, -1.0, 1.0)
    return np.concatenate([pos, quat], axis=1)


def _quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(T, 4) x (T, 4) wxyz Hamilton product."""
    aw, ax, ay, az = a.T
    bw, bx, by, bz = b.T
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=1,
    )
