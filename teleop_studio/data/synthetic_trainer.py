"""The synthetic trainer: a person who moves Baxter's arm by hand so it mirrors the demonstrator's arm.

The trainer copies the *arm posture*, not the hand position: Baxter's upper arm turns by the rotation
the demonstrator's upper arm made since the common neutral pose, its forearm likewise, and its gripper
by the hand's rotation. Baxter's own link lengths carry those directions, so bodies of different
proportions (and elbow habits) give different joints for the same controller position. Multi-point
damped-least-squares IK (elbow, wrist, tool orientation) turns the mirrored posture into joints; the
trainer then lags, wavers, carries a personal bias, and Baxter's joint and velocity limits hold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import lfilter

from teleop_studio.data.synthetic_humans import ArmPosture, smooth_noise
from teleop_studio.robot.description import ArmSpec, BaxterDescription
from teleop_studio.robot.fast_kinematics import fold_arm_chain

_SHOULDER, _ELBOW, _WRIST = 1, 3, 5  # s1, e1 and w1 joint origins: Baxter's shoulder, elbow and wrist


@dataclass(frozen=True)
class TrainerModel:
    """One trainer-demonstrator pairing: reaction, precision and habits."""

    delay_s: float  # reaction time before following
    time_constant_s: float  # first-order catch-up after the delay
    imprecision_rad: float  # std of the slowly wandering joint error
    imprecision_corr_s: float
    bias_rad: tuple[float, ...]  # (7,) constant offset for this session
    swivel_bias_rad: float  # the trainer's own elbow habit, about Baxter's shoulder-wrist axis
    orientation_weight: float  # how much the trainer cares about the gripper's orientation vs the elbow


def sample_trainer(rng: np.random.Generator) -> TrainerModel:
    return TrainerModel(
        delay_s=float(rng.uniform(0.15, 0.3)),
        time_constant_s=float(rng.uniform(0.15, 0.3)),
        imprecision_rad=float(np.deg2rad(rng.uniform(1.5, 3.5))),
        imprecision_corr_s=float(rng.uniform(1.0, 3.0)),
        bias_rad=tuple(float(b) for b in np.deg2rad(rng.normal(0.0, 2.0, 7))),
        swivel_bias_rad=float(rng.normal(0.0, 0.12)),
        orientation_weight=float(rng.uniform(0.2, 0.4)),
    )


class ArmPointKinematics:
    """Batched numpy FK of one Baxter arm: every joint's origin and axis, and the tool-tip pose."""

    def __init__(self, description: BaxterDescription, spec: ArmSpec):
        chain = fold_arm_chain(description, spec)
        self.spec = spec
        self._origins = np.stack(chain.origins)  # (7, 4, 4)
        self._axes = np.stack(chain.axes)  # (7, 3)
        self._T_last_tip = chain.T_last_tip

    def forward(self, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(B, 7) -> joint origins (B, 7, 3), world joint axes (B, 7, 3), T_base_tip (B, 4, 4)."""
        assert q_rad.ndim == 2 and q_rad.shape[1] == 7, q_rad.shape
        B = len(q_rad)
        T = np.broadcast_to(np.eye(4), (B, 4, 4))
        points, axes = np.empty((B, 7, 3)), np.empty((B, 7, 3))
        for i in range(7):
            T = T @ self._origins[i]
            points[:, i], axes[:, i] = T[:, :3, 3], T[:, :3, :3] @ self._axes[i]
            T = T @ _rotations_about(self._axes[i], q_rad[:, i])
        return points, axes, T @ self._T_last_tip


def _rotations_about(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(B,) angles about one unit axis -> (B, 4, 4) (Rodrigues)."""
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    c, s = np.cos(angles)[:, None, None], np.sin(angles)[:, None, None]
    out = np.zeros((len(angles), 4, 4))
    out[:, :3, :3] = np.eye(3) + s * K + (1 - c) * (K @ K)
    out[:, 3, 3] = 1.0
    return out


def minimal_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(T, 3) unit vectors a, b -> (T, 3, 3) the smallest rotation taking a onto b."""
    v = np.cross(a, b)
    c = np.sum(a * b, axis=-1)[:, None, None]
    K = np.zeros((len(a), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    K -= np.transpose(K, (0, 2, 1))
    return np.eye(3) + K + (K @ K) / np.maximum(1 + c, 1e-6)


def _axis_angle(R: np.ndarray) -> np.ndarray:
    """(B, 3, 3) -> (B, 3) rotation vectors (angles below pi)."""
    angle = np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0))
    v = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=-1)
    s = np.linalg.norm(v, axis=-1)
    scale = np.where(s > 1e-9, angle / np.maximum(s, 1e-12), 0.5)
    return v * scale[:, None]


@dataclass(frozen=True)
class MirrorTargets:
    """Where the trainer wants Baxter's elbow and wrist (T, 3) and its tool orientation (T, 3, 3)."""

    elbow_m: np.ndarray
    wrist_m: np.ndarray
    R_tip: np.ndarray


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def hand_to_tip_rotation(side: str) -> np.ndarray:
    """The trainer's gripper orientation in the hand's frame (columns: the tool's axes in hand axes).

    The tool's z axis points out of the gripper along the hand (x), pitched down 1 rad (Ry(-1)) so that a
    level hand puts the gripper forward-and-down over the table, as a hand reaching for an object does.
    The tool then rolls a quarter turn, outward-mirrored per arm, which keeps Baxter's wrist (w0, w2) away from
    its joint limits and from flipping through the w1 = 0 singularity over the demonstrated range (measured
    on the default data: w0/w2 spread ~0.3 rad; without the roll the wrist flips and spreads >1 rad).
    """
    align = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
    return align @ _rot_y(-1.0) @ _rot_z(np.pi / 2 if side == "right" else -np.pi / 2)


def baxter_segment_lengths_m(kin: ArmPointKinematics, q_rad: np.ndarray) -> tuple[float, float]:
    """Shoulder (s1) to elbow (e1) and elbow to wrist (w1) distances; fixed by the links, any q."""
    points, _, _ = kin.forward(q_rad[None])
    return (
        float(np.linalg.norm(points[0, _ELBOW] - points[0, _SHOULDER])),
        float(np.linalg.norm(points[0, _WRIST] - points[0, _ELBOW])),
    )


def mirror_targets(human: ArmPosture, kin: ArmPointKinematics, trainer: TrainerModel) -> MirrorTargets:
    """Point Baxter's upper arm and forearm where the demonstrator's point, on Baxter's own link lengths."""
    q_any = kin.spec.neutral_rad
    points, _, _ = kin.forward(q_any[None])
    upper_len, fore_len = baxter_segment_lengths_m(kin, q_any)
    # s1 moves with s0 on a short horizontal lever; the trainer aims from where it sits at neutral.
    shoulder = points[0, _SHOULDER]
    elbow = shoulder + upper_len * human.upper_arm_dir  # (T, 3)
    wrist = elbow + fore_len * human.forearm_dir
    n = len(elbow)
    axis = wrist - shoulder
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    swivel = _rotations_about_many(axis, np.full(n, trainer.swivel_bias_rad))  # (T, 3, 3)
    elbow = shoulder + np.einsum("tij,tj->ti", swivel, elbow - shoulder)
    return MirrorTargets(elbow_m=elbow, wrist_m=wrist, R_tip=human.R_hand @ hand_to_tip_rotation(kin.spec.side))


def _rotations_about_many(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    K = np.zeros((len(axes), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
    K -= np.transpose(K, (0, 2, 1))
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


# Where a trainer puts Baxter's right arm to match the neutral human pose (the left mirrors it); also the
# rest posture the trainer drifts back to where the task leaves joints free (the wrist rolls at w1 ~ 0).
_HUMAN_NEUTRAL_RIGHT_RAD = np.array([0.3, 0.9, 2.3, 1.2, -0.7, 1.0, 0.7])
_MIRROR_SIGNS = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


def rest_posture_rad(side: str) -> np.ndarray:
    return _HUMAN_NEUTRAL_RIGHT_RAD * (_MIRROR_SIGNS if side == "left" else 1.0)


def track_with_ik(
    kin: ArmPointKinematics,
    targets: MirrorTargets,
    q_start_rad: np.ndarray,
    orientation_weight: float,
    iterations_per_step: int = 4,
    damping: float = 0.03,
    rest_weight: float = 0.05,
) -> np.ndarray:
    """Warm-started multi-point DLS IK along the targets (T steps) -> (T, 7) joints within limits.

    A weak pull toward the rest posture settles the redundant wrist rolls instead of letting them drift.
    """
    lo, hi = kin.spec.lower_rad, kin.spec.upper_rad
    q_rest = rest_posture_rad(kin.spec.side)
    n = len(targets.elbow_m)
    q = np.clip(q_start_rad.astype(np.float64), lo, hi)
    out = np.empty((n, 7))
    regularizer = (damping**2 + rest_weight**2) * np.eye(7)
    for t in range(n):
        for _ in range(iterations_per_step):
            points, axes, T_tip = kin.forward(q[None])
            e_elbow = targets.elbow_m[t] - points[0, _ELBOW]
            e_wrist = targets.wrist_m[t] - points[0, _WRIST]
            e_rot = _axis_angle((targets.R_tip[t] @ T_tip[0, :3, :3].T)[None])[0]
            J = np.zeros((9, 7))
            J[0:3, :_ELBOW] = np.cross(axes[0, :_ELBOW], points[0, _ELBOW] - points[0, :_ELBOW]).T
            J[3:6, :_WRIST] = np.cross(axes[0, :_WRIST], points[0, _WRIST] - points[0, :_WRIST]).T
            J[6:9] = orientation_weight * axes[0].T
            e = np.concatenate([e_elbow, e_wrist, orientation_weight * e_rot])  # (9,)
            dq = np.linalg.solve(J.T @ J + regularizer, J.T @ e + rest_weight**2 * (q_rest - q))  # (7,)
            step = np.abs(dq).max()
            if step > 0.2:
                dq *= 0.2 / step
            q = np.clip(q + dq, lo, hi)
        out[t] = q
    return out


def follow(
    human: ArmPosture,
    kin: ArmPointKinematics,
    trainer: TrainerModel,
    rate_hz: float,
    rng: np.random.Generator,
    ik_rate_hz: float = 10.0,
) -> np.ndarray:
    """The demonstrator's posture track (T samples at ``rate_hz``) -> Baxter's recorded joints (T, 7)."""
    spec = kin.spec
    n = len(human.wrist_m)
    t = np.arange(n) / rate_hz
    stride = max(int(round(rate_hz / ik_rate_hz)), 1)
    keep = np.unique(np.append(np.arange(0, n, stride), n - 1))
    sub = ArmPosture(*(getattr(human, f)[keep] for f in ("shoulder_m", "elbow_m", "wrist_m", "R_hand")))
    targets = mirror_targets(sub, kin, trainer)
    first = MirrorTargets(*(np.repeat(getattr(targets, f)[:1], 25, 0) for f in ("elbow_m", "wrist_m", "R_tip")))
    q_start = track_with_ik(kin, first, rest_posture_rad(spec.side), trainer.orientation_weight)[-1]  # the common start
    q_sub = track_with_ik(kin, targets, q_start, trainer.orientation_weight)
    q_ideal = CubicSpline(t[keep], q_sub, axis=0)(t) if len(keep) > 3 else np.interp(t, t[keep], q_sub)  # (T, 7)

    delay = int(round(trainer.delay_s * rate_hz))
    q_late = np.concatenate([np.repeat(q_ideal[:1], delay, 0), q_ideal[: n - delay]]) if delay else q_ideal
    alpha = (1 / rate_hz) / (trainer.time_constant_s + 1 / rate_hz)
    zi = (1 - alpha) * q_late[:1]  # start settled at the first pose
    q_lag, _ = lfilter([alpha], [1, -(1 - alpha)], q_late, axis=0, zi=zi)
    wander = trainer.imprecision_rad * smooth_noise(rng, n, 7, rate_hz, trainer.imprecision_corr_s)
    q_wanted = q_lag + np.asarray(trainer.bias_rad) + wander  # (T, 7)
    return limited(q_wanted, spec, rate_hz)


def limited(q_rad: np.ndarray, spec: ArmSpec, rate_hz: float) -> np.ndarray:
    """Clamp (T, 7) joints to the position limits and each step to 95 % of the velocity limits."""
    q = np.clip(q_rad, spec.lower_rad, spec.upper_rad)
    max_step = 0.95 * spec.velocity_limit_rad_s / rate_hz  # (7,)
    out = np.empty_like(q)
    out[0] = q[0]
    for i in range(1, len(q)):
        out[i] = out[i - 1] + np.clip(q[i] - out[i - 1], -max_step, max_step)
    return out
