"""The seed's offline metrics: joint RMSE (Table I), end-effector distance (Table II) and the cosine
similarity over time of each end-effector quaternion component (Table III).

numpy only; forward kinematics is imported when first needed, so importing this module stays cheap.
"""

from __future__ import annotations

from typing import cast

import numpy as np

QUAT_COMPONENTS: tuple[str, ...] = ("x", "y", "z", "w")  # the seed's Table III order
_XYZW_FROM_WXYZ = [1, 2, 3, 0]  # column picks for the seed's x, y, z, w (not a frame conversion: a table order)


def _check_joints(q_pred_rad: np.ndarray, q_true_rad: np.ndarray) -> None:
    assert q_pred_rad.ndim == 2 and q_pred_rad.shape[1] == 7, q_pred_rad.shape
    assert q_pred_rad.shape == q_true_rad.shape, (q_pred_rad.shape, q_true_rad.shape)


def joint_rmse_rad(q_pred_rad: np.ndarray, q_true_rad: np.ndarray) -> float:
    """(N, 7), (N, 7) -> root of the mean squared error over every sample and joint (the seed's RMSE)."""
    _check_joints(q_pred_rad, q_true_rad)
    return float(np.sqrt(np.mean((q_pred_rad - q_true_rad) ** 2)))


def per_sample_error_rad(q_pred_rad: np.ndarray, q_true_rad: np.ndarray) -> np.ndarray:
    """(N, 7), (N, 7) -> (N,) each sample's RMS error over its 7 joints (the paired test's samples)."""
    _check_joints(q_pred_rad, q_true_rad)
    return np.sqrt(np.mean((q_pred_rad - q_true_rad) ** 2, axis=1))  # (N,)


def end_effector_poses(side: str, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 7) joints -> base-frame end-effector positions (N, 3) in metres and quaternions (N, 4) wxyz, w >= 0."""
    from teleop_studio.geometry import quat_wxyz_from_matrix
    from teleop_studio.robot.description import ArmSide
    from teleop_studio.robot.kinematics import arm_kinematics

    assert side in ("left", "right"), side
    assert q_rad.ndim == 2 and q_rad.shape[1] == 7, q_rad.shape
    kinematics = arm_kinematics(cast(ArmSide, side))
    T_base_ee = np.asarray(kinematics.forward(np.asarray(q_rad, dtype=np.float64)), dtype=np.float64)
    T_base_ee = T_base_ee.reshape(len(q_rad), 4, 4)  # (N, 4, 4)
    quat_wxyz = quat_wxyz_from_matrix(T_base_ee[:, :3, :3]).reshape(len(q_rad), 4)  # (N, 4)
    return T_base_ee[:, :3, 3].copy(), quat_wxyz


def mean_distance_m(p_pred_m: np.ndarray, p_true_m: np.ndarray) -> float:
    """(N, 3), (N, 3) -> mean Euclidean distance in metres (the seed's Table II)."""
    assert p_pred_m.shape == p_true_m.shape and p_pred_m.shape[-1] == 3, (p_pred_m.shape, p_true_m.shape)
    return float(np.mean(np.linalg.norm(p_pred_m - p_true_m, axis=-1)))


def continuous_quats(quat_wxyz: np.ndarray) -> np.ndarray:
    """(N, 4) wxyz time series -> the same rotations with each sample on the previous sample's sign.

    FK's quaternions are canonical (w >= 0); where the true w crosses zero that convention flips x, y and z
    between neighbouring samples, and a component's "series" would jump for no change in the rotation.
    """
    assert quat_wxyz.ndim == 2 and quat_wxyz.shape[1] == 4, quat_wxyz.shape
    flips = np.sum(quat_wxyz[1:] * quat_wxyz[:-1], axis=1) < 0.0  # (N-1,) sign changes between neighbours
    signs = np.concatenate([[1.0], np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)])  # (N,)
    return quat_wxyz * signs[:, None]


def align_quat_signs(quat_pred_wxyz: np.ndarray, quat_true_wxyz: np.ndarray) -> np.ndarray:
    """(N, 4), (N, 4) -> the predicted quaternions flipped to the truth's hemisphere sample by sample.

    q and -q are one rotation; without this a prediction that is right but on the other sign would score
    as anti-correlated in Table III.
    """
    assert quat_pred_wxyz.shape == quat_true_wxyz.shape and quat_pred_wxyz.shape[-1] == 4, quat_pred_wxyz.shape
    dots = np.sum(quat_pred_wxyz * quat_true_wxyz, axis=-1, keepdims=True)  # (N, 1)
    return np.where(dots < 0.0, -quat_pred_wxyz, quat_pred_wxyz)


def component_cosines(quat_pred_wxyz: np.ndarray, quat_true_wxyz: np.ndarray) -> dict[str, float]:
    """(N, 4), (N, 4) wxyz -> {"x", "y", "z", "w"}: cosine similarity over time of each component's series
    (seed eq. 5: A.B / (|A||B|), A and B the component's N values), after sign alignment."""
    aligned = align_quat_signs(quat_pred_wxyz, quat_true_wxyz)[:, _XYZW_FROM_WXYZ]  # (N, 4) xyzw
    truth = quat_true_wxyz[:, _XYZW_FROM_WXYZ]  # (N, 4) xyzw
    norms = np.linalg.norm(aligned, axis=0) * np.linalg.norm(truth, axis=0)  # (4,)
    with np.errstate(invalid="ignore", divide="ignore"):
        cosines = np.sum(aligned * truth, axis=0) / norms  # (4,); NaN only for an all-zero component series
    return {c: float(v) for c, v in zip(QUAT_COMPONENTS, cosines)}
