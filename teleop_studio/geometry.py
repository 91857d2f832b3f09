"""Rigid transforms and the one quaternion-order conversion pair of the package.

viser (and our public types) use wxyz; pybullet and WebXR use xyzw. Nobody reorders quaternion
components anywhere else: call :func:`wxyz_from_xyzw` / :func:`xyzw_from_wxyz`.
"""

from __future__ import annotations

import math

import numpy as np


def wxyz_from_xyzw(quat_xyzw: np.ndarray) -> np.ndarray:
    """Reorder (..., 4) xyzw quaternions (pybullet, WebXR) to wxyz (viser, ours)."""
    quat_xyzw = np.asarray(quat_xyzw, dtype=np.float64)
    assert quat_xyzw.shape[-1] == 4, quat_xyzw.shape
    return quat_xyzw[..., [3, 0, 1, 2]]


def xyzw_from_wxyz(quat_wxyz: np.ndarray) -> np.ndarray:
    """Reorder (..., 4) wxyz quaternions to xyzw."""
    quat_wxyz = np.asarray(quat_wxyz, dtype=np.float64)
    assert quat_wxyz.shape[-1] == 4, quat_wxyz.shape
    return quat_wxyz[..., [1, 2, 3, 0]]


def matrix_from_quat_wxyz(quat_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) unit wxyz quaternions -> (..., 3, 3) rotation matrices."""
    q = np.asarray(quat_wxyz, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rot = np.empty(q.shape[:-1] + (3, 3))
    rot[..., 0, 0] = 1 - 2 * (y * y + z * z)
    rot[..., 0, 1] = 2 * (x * y - w * z)
    rot[..., 0, 2] = 2 * (x * z + w * y)
    rot[..., 1, 0] = 2 * (x * y + w * z)
    rot[..., 1, 1] = 1 - 2 * (x * x + z * z)
    rot[..., 1, 2] = 2 * (y * z - w * x)
    rot[..., 2, 0] = 2 * (x * z - w * y)
    rot[..., 2, 1] = 2 * (y * z + w * x)
    rot[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return rot


def quat_wxyz_from_matrix(rot: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit wxyz quaternions with w >= 0 (vectorized)."""
    rot = np.asarray(rot, dtype=np.float64)
    assert rot.shape[-2:] == (3, 3), rot.shape
    if rot.shape == (3, 3):  # one matrix: plain floats are ~10x faster than the batched path (gateway, recorder)
        return _quat_wxyz_from_one_matrix(rot)
    m = rot.reshape(-1, 3, 3)
    m00, m11, m22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    # Four candidate (unnormalized) quaternions, one per largest component; pick the best conditioned one.
    candidates = np.stack(
        [
            np.stack(
                [1 + m00 + m11 + m22, m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]], -1
            ),
            np.stack(
                [m[:, 2, 1] - m[:, 1, 2], 1 + m00 - m11 - m22, m[:, 0, 1] + m[:, 1, 0], m[:, 0, 2] + m[:, 2, 0]], -1
            ),
            np.stack(
                [m[:, 0, 2] - m[:, 2, 0], m[:, 0, 1] + m[:, 1, 0], 1 - m00 + m11 - m22, m[:, 1, 2] + m[:, 2, 1]], -1
            ),
            np.stack(
                [m[:, 1, 0] - m[:, 0, 1], m[:, 0, 2] + m[:, 2, 0], m[:, 1, 2] + m[:, 2, 1], 1 - m00 - m11 + m22], -1
            ),
        ],
        axis=1,
    )  # (N, 4 candidates, 4)
    best = np.argmax(
        np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1), -1
    )
    out = candidates[np.arange(len(m)), best]  # (N, 4)
    out /= np.linalg.norm(out, axis=-1, keepdims=True)
    out *= np.where(out[:, :1] < 0, -1.0, 1.0)
    return out.reshape(rot.shape[:-2] + (4,))


def _quat_wxyz_from_one_matrix(m: np.ndarray) -> np.ndarray:
    """Shepperd's method on one 3x3: the same choice of the best-conditioned component as the batched path."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m.tolist()
    traces = (1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22)
    best = max(range(4), key=traces.__getitem__)
    q = (
        (traces[0], m21 - m12, m02 - m20, m10 - m01),
        (m21 - m12, traces[1], m01 + m10, m02 + m20),
        (m02 - m20, m01 + m10, traces[2], m12 + m21),
        (m10 - m01, m02 + m20, m12 + m21, traces[3]),
    )[best]
    norm = math.sqrt(sum(c * c for c in q))
    sign = -1.0 if q[0] < 0 else 1.0
    return np.array([sign * c / norm for c in q])


def transform_from_pos_quat_wxyz(pos: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    """(..., 3) positions and (..., 4) wxyz quaternions -> (..., 4, 4) homogeneous transforms."""
    pos = np.asarray(pos, dtype=np.float64)
    rot = matrix_from_quat_wxyz(quat_wxyz)
    T = np.zeros(rot.shape[:-2] + (4, 4))
    T[..., :3, :3] = rot
    T[..., :3, 3] = pos
    T[..., 3, 3] = 1.0
    return T


def quat_angle_between_rad(quat_a_wxyz: np.ndarray, quat_b_wxyz: np.ndarray) -> np.ndarray:
    """Smallest rotation angle (rad) between two (..., 4) unit quaternions, sign-invariant."""
    a = np.asarray(quat_a_wxyz, dtype=np.float64)
    b = np.asarray(quat_b_wxyz, dtype=np.float64)
    dot = np.abs(np.sum(a * b, axis=-1)) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return 2.0 * np.arccos(np.clip(dot, -1.0, 1.0))


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z) -> 3x3 rotation matrix."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
