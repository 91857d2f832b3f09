import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from teleop_studio.geometry import (
    matrix_from_quat_wxyz,
    quat_angle_between_rad,
    quat_wxyz_from_matrix,
    rpy_to_matrix,
    wxyz_from_xyzw,
    xyzw_from_wxyz,
)

quats = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1)


@settings(max_examples=60, derandomize=True)
@given(quats)
def test_order_round_trip(q):
    q = np.array(q)
    np.testing.assert_array_equal(xyzw_from_wxyz(wxyz_from_xyzw(q)), q)
    assert wxyz_from_xyzw(np.array([0.0, 0.0, 0.0, 1.0])).tolist() == [1.0, 0.0, 0.0, 0.0]


@settings(max_examples=60, derandomize=True)
@given(quats)
def test_matrix_round_trip(q):
    q = np.array(q) / np.linalg.norm(q)
    R = matrix_from_quat_wxyz(q)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert quat_angle_between_rad(quat_wxyz_from_matrix(R), q) < 1e-6


def test_matrix_matches_pybullet():
    import pybullet as p

    rng = np.random.default_rng(0)
    for _ in range(20):
        q_xyzw = rng.normal(size=4)
        q_xyzw /= np.linalg.norm(q_xyzw)
        expected = np.array(p.getMatrixFromQuaternion(q_xyzw.tolist())).reshape(3, 3)
        np.testing.assert_allclose(matrix_from_quat_wxyz(wxyz_from_xyzw(q_xyzw)), expected, atol=1e-6)
        rpy = rng.uniform(-3, 3, size=3)
        expected_rpy = np.array(p.getMatrixFromQuaternion(p.getQuaternionFromEuler(rpy.tolist()))).reshape(3, 3)
        np.testing.assert_allclose(rpy_to_matrix(rpy), expected_rpy, atol=1e-6)


@settings(max_examples=60, derandomize=True)
@given(quats)
def test_single_and_batched_matrix_conversion_agree(q):
    q = np.array(q) / np.linalg.norm(q)
    R = matrix_from_quat_wxyz(q)
    np.testing.assert_allclose(quat_wxyz_from_matrix(R), quat_wxyz_from_matrix(R[None])[0], atol=1e-12)
