"""The operator's mental model of the mapping: how far, and which way, the gripper goes when the hand moves.

A person starts from "moving my hand by d moves the gripper by about d, in the robot's axes" (the identity)
and adapts it from what they see, as people adapt to a rotated or scaled visuomotor mapping within a
few movements: after each stroke, the seen gripper motion updates a local 3x3 estimate ``J`` (a Broyden
rank-one update, gripper metres per hand metre). Strokes then aim through ``J``'s damped inverse.

So a retargeter whose hand-to-gripper map is the identity costs nothing to learn; one with the wrong gain,
cross-talk between axes or a map that bends across the workspace costs strokes, overshoots and time; a
dead one teaches the person that nothing moves (``J`` shrinks) until they give up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_MIN_GAIN, _MAX_GAIN = 0.25, 4.0


@dataclass(frozen=True)
class MentalModelStyle:
    adaptation_rate: float = 0.4  # fraction of a stroke's surprise folded into the estimate
    min_stroke_m: float = 0.015  # smaller hand motions are too small to learn from (noise)
    damping: float = 0.15  # of the inverse: weak directions are not chased with huge hand motions
    max_stroke_m: float = 0.15  # a person's longest single corrective stroke, when sure of the mapping
    min_trusted_stroke_m: float = 0.03  # the longest when it keeps surprising them


class MentalModel:
    """Running estimate of d(gripper)/d(hand) and the strokes it implies."""

    def __init__(self, style: MentalModelStyle | None = None):
        self.style = style or MentalModelStyle()
        self.J = np.eye(3)  # (3, 3) world gripper motion per operator-frame hand motion
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # (hand moved so far, tip seen) at a look
        self.updates = 0
        self._trust = 0.5  # the identity is a guess until a stroke or two confirm it

    def predict(self, hand_moved_m: np.ndarray) -> np.ndarray:
        """(3,) the gripper motion expected from (3,) hand motion."""
        return self.J @ np.asarray(hand_moved_m)

    @property
    def trust(self) -> float:
        """0..1: how well the last strokes went as predicted; a person makes short strokes when unsure."""
        return self._trust

    def stroke_for(self, error_m: np.ndarray, max_stroke_m: float | None = None) -> np.ndarray:
        """(3,) the hand motion expected to move the gripper by (3,) ``error_m`` (damped least squares),
        no longer than the person dares with the trust they have in the model (and ``max_stroke_m``)."""
        J, lam = self.J, self.style.damping
        hand = np.linalg.solve(J.T @ J + lam**2 * np.eye(3), J.T @ np.asarray(error_m))
        length = float(np.linalg.norm(hand))
        limit = self.style.min_trusted_stroke_m + self._trust * (
            self.style.max_stroke_m - self.style.min_trusted_stroke_m
        )
        if max_stroke_m is not None:
            limit = min(limit, max_stroke_m)
        return hand * min(1.0, limit / max(length, 1e-12))

    def observe(self, hand_moved_m: np.ndarray, tip_seen_m: np.ndarray, *, trusted: bool = True) -> None:
        """Learn from the gripper motion seen since the last look, for the (engaged) hand motion made since.

        ``trusted=False`` (the gripper was still moving on its own when the stroke began, e.g. catching up
        after engage) only re-anchors: that motion was not the hand's doing.
        """
        hand, tip = np.asarray(hand_moved_m, dtype=np.float64), np.asarray(tip_seen_m, dtype=np.float64)
        if self._last is not None and trusted:
            dh, dp = hand - self._last[0], tip - self._last[1]
            if float(np.linalg.norm(dh)) < self.style.min_stroke_m:
                return  # keep the older reference until the hand has moved enough to tell
            surprise = dp - self.J @ dh
            miss = float(np.linalg.norm(surprise)) / max(float(np.linalg.norm(self.J @ dh)), float(np.linalg.norm(dp)))
            self._trust += 0.5 * (float(np.clip(1.0 - miss, 0.0, 1.0)) - self._trust)
            J = self.J + self.style.adaptation_rate * np.outer(surprise, dh) / float(dh @ dh)
            U, S, Vt = np.linalg.svd(J)  # nobody believes in a 10x gain, or in a direction that does nothing
            self.J = U @ np.diag(np.clip(S, _MIN_GAIN, _MAX_GAIN)) @ Vt
            self.updates += 1
        self._last = (hand.copy(), tip.copy())


# The same kind of estimate serves for turning: "turning my hand by r (a rotation vector, rad) turns the
# gripper by about r", adapted from the turns seen. Radians instead of metres; a person turns the wrist
# in strokes of up to ~20 degrees.
TURN_MODEL = MentalModelStyle(
    adaptation_rate=0.4, min_stroke_m=0.05, damping=0.15, max_stroke_m=0.35, min_trusted_stroke_m=0.1
)


def rotvec_from_matrix(R: np.ndarray) -> np.ndarray:
    """(3,) rotation vector (axis times angle, rad) of a (3, 3) rotation."""
    R = np.asarray(R, dtype=np.float64)
    cos = float(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
    angle = float(np.arccos(cos))
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-6:
        return 0.5 * axis
    if np.pi - angle < 1e-3:  # near a half turn the antisymmetric part vanishes: take the axis from R + I
        column = int(np.argmax(np.diag(R)))
        v = (R[:, column] + np.eye(3)[column]) / np.sqrt(2.0 * (1.0 + R[column, column]))
        return angle * v
    return angle * axis / (2.0 * np.sin(angle))


def matrix_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of a (3,) rotation vector (Rodrigues)."""
    r = np.asarray(rotvec, dtype=np.float64)
    angle = float(np.linalg.norm(r))
    if angle < 1e-12:
        return np.eye(3)
    k = r / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)
