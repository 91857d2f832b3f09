"""Device coordinate conventions -> the operator frame (x forward, y left, z up, metres, right-handed).

- WebXR (and OpenXR): right-handed, y up, -z forward, x right.
- Unity (the recorded sessions in ``vr_tracking/``): left-handed, y up, z forward, x right, centimetres there.

A pose converts as ``p' = C p`` and ``R' = C R C^T``. For Unity ``C`` is a reflection (det -1): the
conjugation still yields a proper rotation, but the quaternion's vector part flips sign, so we go through
matrices rather than reorder components by hand.
"""

from __future__ import annotations

import numpy as np

from teleop_studio.geometry import matrix_from_quat_wxyz, quat_wxyz_from_matrix

C_OPERATOR_FROM_WEBXR = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
C_OPERATOR_FROM_UNITY = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _convert(C: np.ndarray, position: np.ndarray, quat_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    position = np.asarray(position, dtype=np.float64)
    assert position.shape[-1] == 3 and np.shape(quat_wxyz)[-1] == 4
    R = matrix_from_quat_wxyz(quat_wxyz)  # (..., 3, 3)
    R_op = C @ R @ C.T
    return position @ C.T, quat_wxyz_from_matrix(R_op)


def operator_from_webxr(position_m: np.ndarray, quat_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 3) metres and (..., 4) wxyz in WebXR's frame -> the operator frame."""
    return _convert(C_OPERATOR_FROM_WEBXR, position_m, quat_wxyz)


def operator_from_unity(position_m: np.ndarray, quat_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 3) metres and (..., 4) wxyz in Unity's left-handed frame -> the operator frame."""
    return _convert(C_OPERATOR_FROM_UNITY, position_m, quat_wxyz)
