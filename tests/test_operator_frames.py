import numpy as np

from teleop_studio.geometry import matrix_from_quat_wxyz
from teleop_studio.operators.frames import operator_from_unity, operator_from_webxr


def test_webxr_axes_map_to_operator_axes():
    # WebXR: -z is forward, +x right, +y up -> operator +x forward, -y right, +z up.
    pos, _ = operator_from_webxr(np.array([[0, 0, -1.0], [1.0, 0, 0], [0, 1.0, 0]]), np.tile([1.0, 0, 0, 0], (3, 1)))
    np.testing.assert_allclose(pos, [[1, 0, 0], [0, -1, 0], [0, 0, 1]], atol=1e-12)


def test_unity_axes_map_and_yaw_keeps_its_sense():
    pos, _ = operator_from_unity(np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]]), np.tile([1.0, 0, 0, 0], (3, 1)))
    np.testing.assert_allclose(pos, [[1, 0, 0], [0, -1, 0], [0, 0, 1]], atol=1e-12)
    # Unity yaw of +90 deg about +y (left-handed: turns forward z toward right x) must turn the operator's
    # forward (+x) toward its right (-y).
    q_unity = np.array([np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0])
    _, q_op = operator_from_unity(np.zeros(3), q_unity)
    np.testing.assert_allclose(matrix_from_quat_wxyz(q_op) @ [1, 0, 0], [0, -1, 0], atol=1e-9)


def test_webxr_rotation_is_conjugated():
    # WebXR yaw +90 deg about +y (right-handed: turns forward -z toward left -x) -> operator turns left (+y).
    q = np.array([np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0])
    _, q_op = operator_from_webxr(np.zeros(3), q)
    np.testing.assert_allclose(matrix_from_quat_wxyz(q_op) @ [1, 0, 0], [0, 1, 0], atol=1e-9)
