"""The correspondence models' 14 inputs, computed the same way for a live frame and for a training array.

Per sample: left controller position minus headset position (3), left quaternion wxyz (4), right controller
position minus headset position (3), right quaternion wxyz (4), as the seed does ("after subtracting the
headset's translation"). Only the head's position is subtracted, not its rotation, so looking around does not
move the arms. Quaternions are put in the w >= 0 hemisphere: q and -q are the same rotation, and a regressor
must not see two inputs for one hand pose (WebXR streams either sign).
"""

from __future__ import annotations

import numpy as np

from teleop_studio.types import OperatorFrame

FEATURE_NAMES: tuple[str, ...] = tuple(
    f"{hand}_{part}" for hand in ("left", "right") for part in ("dx", "dy", "dz", "qw", "qx", "qy", "qz")
)
N_FEATURES = len(FEATURE_NAMES)


def canonical_quats_wxyz(quats: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz -> the same rotations with w >= 0."""
    return np.where(quats[..., :1] < 0.0, -quats, quats)


def features_from_poses(headset: np.ndarray, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """(T, 7) head, left and right poses (xyz, wxyz) -> (T, 14) inputs in FEATURE_NAMES order."""
    return np.concatenate(
        [
            left[:, :3] - headset[:, :3],
            canonical_quats_wxyz(left[:, 3:]),
            right[:, :3] - headset[:, :3],
            canonical_quats_wxyz(right[:, 3:]),
        ],
        axis=1,
    )


def frame_features(frame: OperatorFrame) -> np.ndarray:
    """One live operator frame -> (14,) inputs; both controllers must be tracked."""
    if frame.left is None or frame.right is None:
        missing = [side for side in ("left", "right") if getattr(frame, side) is None]
        raise ValueError(f"frame {frame.sequence} has no {' or '.join(missing)} controller; the models need both")
    head = frame.head.position_m
    left, right = frame.left.grip, frame.right.grip
    out = np.empty(N_FEATURES)
    out[0:3] = np.subtract(left.position_m, head)
    out[3:7] = left.quat_wxyz
    out[7:10] = np.subtract(right.position_m, head)
    out[10:14] = right.quat_wxyz
    if out[3] < 0.0:
        out[3:7] *= -1.0
    if out[10] < 0.0:
        out[10:14] *= -1.0
    return out
