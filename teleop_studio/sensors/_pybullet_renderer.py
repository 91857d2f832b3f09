"""Fallback renderer: pybullet's CPU TinyRenderer in a private DIRECT client.

Far slower than EGL (full-resolution meshes, single-threaded), but it needs no GL driver at all, so sensors
still work on a machine without libEGL. It loads the same URDF and the same primitive objects.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pybullet as pb

from teleop_studio.geometry import quat_wxyz_from_matrix, xyzw_from_wxyz
from teleop_studio.robot.description import load_baxter
from teleop_studio.sensors._backend import SensorRenderer
from teleop_studio.sensors._scene import FLOOR_HALF_SIZE_M, FLOOR_RGB, PosedScene
from teleop_studio.types import CameraIntrinsics, ObjectSpec

_GL_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0, 1.0])  # GL camera looks down -z with y up


class PybulletRenderer(SensorRenderer):
    name = "pybullet"

    def __init__(self, objects: Sequence[ObjectSpec]):
        self._client = pb.connect(pb.DIRECT)
        c = self._client
        self._robot = pb.loadURDF(str(load_baxter().urdf_path), useFixedBase=True, physicsClientId=c)
        self._joint_index = {
            pb.getJointInfo(self._robot, j, physicsClientId=c)[1].decode(): j
            for j in range(pb.getNumJoints(self._robot, physicsClientId=c))
        }
        self._objects = [self._visual_body(spec) for spec in objects]
        floor = pb.createVisualShape(
            pb.GEOM_BOX,
            halfExtents=[FLOOR_HALF_SIZE_M, FLOOR_HALF_SIZE_M, 0.001],
            rgbaColor=[*FLOOR_RGB, 1.0],
            physicsClientId=c,
        )
        self._floor = pb.createMultiBody(0, -1, floor, basePosition=[0, 0, -0.001], physicsClientId=c)

    def _visual_body(self, spec: ObjectSpec) -> int:
        c, size = self._client, spec.size_m
        if spec.shape == "box":
            shape = pb.createVisualShape(pb.GEOM_BOX, halfExtents=size[:3], rgbaColor=spec.rgba, physicsClientId=c)
        elif spec.shape == "cylinder":
            shape = pb.createVisualShape(
                pb.GEOM_CYLINDER, radius=size[0], length=size[1], rgbaColor=spec.rgba, physicsClientId=c
            )
        else:
            shape = pb.createVisualShape(pb.GEOM_SPHERE, radius=size[0], rgbaColor=spec.rgba, physicsClientId=c)
        return pb.createMultiBody(0, -1, shape, physicsClientId=c)

    def _pose(self, scene: PosedScene, robot_only: bool) -> None:
        c, snapshot = self._client, scene.snapshot
        T = np.asarray(snapshot.T_world_base)
        quat = xyzw_from_wxyz(quat_wxyz_from_matrix(T[:3, :3]))
        pb.resetBasePositionAndOrientation(self._robot, T[:3, 3], quat, physicsClientId=c)
        for name, value in snapshot.joint_positions.items():
            if name in self._joint_index:
                pb.resetJointState(self._robot, self._joint_index[name], value, physicsClientId=c)
        poses = np.asarray(snapshot.object_poses).reshape(-1, 7)
        far_away = [0.0, 0.0, -1000.0]
        for body, pose in zip(self._objects, poses, strict=True):
            position = far_away if robot_only else pose[:3]
            pb.resetBasePositionAndOrientation(body, position, xyzw_from_wxyz(pose[3:]), physicsClientId=c)
        floor_z = -1000.0 if robot_only else -0.001
        pb.resetBasePositionAndOrientation(self._floor, [0, 0, floor_z], [0, 0, 0, 1], physicsClientId=c)

    def render(
        self,
        intrinsics: CameraIntrinsics,
        T_world_optical: np.ndarray,
        scene: PosedScene,
        rgba_out: np.ndarray,
        depth_out: np.ndarray,
        robot_only: bool = False,
        coarse: bool = False,
    ) -> None:
        k = intrinsics
        assert rgba_out.shape == (k.height_px, k.width_px, 4), rgba_out.shape
        assert depth_out.shape == (k.height_px, k.width_px), depth_out.shape
        self._pose(scene, robot_only)
        view = _GL_FROM_OPTICAL @ np.linalg.inv(T_world_optical)
        _, _, rgba, depth_buffer, _ = pb.getCameraImage(
            k.width_px,
            k.height_px,
            viewMatrix=view.T.reshape(-1).tolist(),  # pybullet wants column-major
            projectionMatrix=_gl_projection(k).T.reshape(-1).tolist(),
            renderer=pb.ER_TINY_RENDERER,
            physicsClientId=self._client,
        )
        rgba_out[:] = np.asarray(rgba, dtype=np.uint8).reshape(k.height_px, k.width_px, 4)
        d = np.asarray(depth_buffer, dtype=np.float32).reshape(k.height_px, k.width_px)
        n, f = k.near_m, k.far_m
        z = (f * n / (f - (f - n) * d)).astype(np.float32)  # non-linear depth buffer -> metric z
        depth_out[:] = np.where(d < 0.99999, z, np.float32(0.0))

    def release(self) -> None:
        if pb.isConnected(self._client):
            pb.disconnect(self._client)


def _gl_projection(k: CameraIntrinsics) -> np.ndarray:
    """Classic y-up OpenGL projection for the pinhole ``k`` (pybullet flips rows to top-first itself)."""
    w, h, n, f = k.width_px, k.height_px, k.near_m, k.far_m
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * k.fx_px / w
    P[0, 2] = -(2.0 * (k.cx_px + 0.5) / w - 1.0)
    P[1, 1] = 2.0 * k.fy_px / h
    P[1, 2] = -(1.0 - 2.0 * (k.cy_px + 0.5) / h)
    P[2, 2] = -(f + n) / (f - n)
    P[2, 3] = -2.0 * f * n / (f - n)
    P[3, 2] = -1.0
    return P
