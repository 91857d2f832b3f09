"""What the console draws in 3-D: the robot, the scene objects, the head cloud and the operator.

The robot is drawn from our own simplified meshes, one viser frame per link posed from
``TreeKinematics``: ViserUrdf's ``update_cfg`` re-solves FK through yourdfpy (9-15 ms a call, measured)
and ships the full 410k-triangle meshes (4.9 MB) to each browser; this is ~1 ms and a fraction of the bytes.
All updates of one tick go out inside ``server.atomic()`` so the browser never shows a half-posed robot.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import viser

from teleop_studio.geometry import quat_wxyz_from_matrix
from teleop_studio.robot.fast_kinematics import NumpyTreeKinematics
from teleop_studio.sensors import load_robot_meshes
from teleop_studio.types import ObjectSpec, OperatorFrame, PointCloud, SensorSnapshot

CONSOLE_MESH_RATIO = 0.1  # the console needs the look, not the 0.2 ratio the depth fidelity needs


class RobotView:
    def __init__(self, server: viser.ViserServer, kinematics: NumpyTreeKinematics, root: str = "/world/robot"):
        self.server, self.kinematics, self.root = server, kinematics, root
        meshes = load_robot_meshes(CONSOLE_MESH_RATIO)
        self.frames: dict[str, viser.FrameHandle] = {}
        for link in sorted(set(meshes.link_names)):
            self.frames[link] = server.scene.add_frame(f"{root}/{link}", show_axes=False)
        self._links = tuple(self.frames)
        for i, (link, verts, faces) in enumerate(zip(meshes.link_names, meshes.vertices_link_m, meshes.faces)):
            color = tuple(int(255 * c) for c in meshes.rgb[i])
            server.scene.add_mesh_simple(f"{root}/{link}/part_{i}", vertices=verts, faces=faces, color=color)  # type: ignore[arg-type]

    def update(self, snapshot: SensorSnapshot) -> None:
        transforms = self.kinematics.link_transforms(snapshot.joint_positions)
        T = snapshot.T_world_base @ np.stack([transforms[link] for link in self._links])  # (L, 4, 4)
        quats = quat_wxyz_from_matrix(T[:, :3, :3])  # (L, 4)
        for i, frame in enumerate(self.frames.values()):
            frame.position, frame.wxyz = T[i, :3, 3], quats[i]


class ObjectsView:
    def __init__(self, server: viser.ViserServer, objects: Sequence[ObjectSpec], root: str = "/world/objects"):
        self.handles = []
        for spec in objects:
            name = f"{root}/{spec.name}"
            rgb = (int(255 * spec.rgba[0]), int(255 * spec.rgba[1]), int(255 * spec.rgba[2]))
            handle: viser.BoxHandle | viser.CylinderHandle | viser.IcosphereHandle
            opacity = spec.rgba[3] if spec.rgba[3] < 1.0 else None
            if spec.shape == "box":
                handle = server.scene.add_box(
                    name,
                    dimensions=(2 * spec.size_m[0], 2 * spec.size_m[1], 2 * spec.size_m[2]),
                    color=rgb,
                    opacity=opacity,
                )
            elif spec.shape == "cylinder":
                handle = server.scene.add_cylinder(
                    name, radius=spec.size_m[0], height=spec.size_m[1], color=rgb, opacity=opacity
                )
            else:
                handle = server.scene.add_icosphere(name, radius=spec.size_m[0], color=rgb, opacity=opacity)
            self.handles.append(handle)

    def update(self, snapshot: SensorSnapshot) -> None:
        for handle, pose in zip(self.handles, snapshot.object_poses):
            handle.position, handle.wxyz = pose[:3], pose[3:]


def decimate_cloud(cloud: PointCloud, max_points: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Every k-th point so the wire carries at most ``max_points`` (None = full density)."""
    n = len(cloud.points_base_m)
    if max_points is None or n <= max_points:
        return cloud.points_base_m, cloud.colors_rgb
    step = int(np.ceil(n / max_points))
    return cloud.points_base_m[::step], cloud.colors_rgb[::step]


class CloudView:
    """The head camera's cloud, drawn in the robot base frame (its parent node carries T_world_base)."""

    def __init__(self, server: viser.ViserServer, T_world_base: np.ndarray, root: str = "/world/base"):
        self.server = server
        self.base = server.scene.add_frame(
            root, position=T_world_base[:3, 3], wxyz=quat_wxyz_from_matrix(T_world_base[:3, :3]), show_axes=False
        )
        self.name = f"{root}/head_cloud"
        self.handle: viser.PointCloudHandle | None = None

    def update(self, cloud: PointCloud, max_points: int | None) -> None:
        points, colors = decimate_cloud(cloud, max_points)
        if self.handle is None:
            self.handle = self.server.scene.add_point_cloud(self.name, points=points, colors=colors, point_size=0.006)
        else:
            self.handle.points, self.handle.colors = points, colors


class OperatorView:
    """The operator's head and controller frames (and hand joints), placed facing the robot across the table."""

    def __init__(self, server: viser.ViserServer, T_world_operator: np.ndarray, root: str = "/world/operator"):
        self.root_frame = server.scene.add_frame(
            root,
            position=T_world_operator[:3, 3],
            wxyz=quat_wxyz_from_matrix(T_world_operator[:3, :3]),
            show_axes=False,
        )
        self.head = server.scene.add_frame(f"{root}/head", axes_length=0.12, axes_radius=0.006)
        self.hands = {
            side: server.scene.add_frame(f"{root}/{side}", axes_length=0.08, axes_radius=0.004)
            for side in ("left", "right")
        }
        self.joints = {
            side: server.scene.add_point_cloud(
                f"{root}/{side}_joints",
                points=np.zeros((25, 3)),
                colors=(240, 200, 160),
                point_size=0.01,
                visible=False,
            )
            for side in ("left", "right")
        }

    def update(self, frame: OperatorFrame | None) -> None:
        if frame is None:
            return
        self.head.position, self.head.wxyz = frame.head.position_m, frame.head.quat_wxyz
        for side in ("left", "right"):
            ctrl = getattr(frame, side)
            self.hands[side].visible = ctrl is not None
            if ctrl is None:
                self.joints[side].visible = False
                continue
            self.hands[side].position, self.hands[side].wxyz = ctrl.grip.position_m, ctrl.grip.quat_wxyz
            if ctrl.hand_joints is not None:
                self.joints[side].points = ctrl.hand_joints[:, :3]
                self.joints[side].visible = True
