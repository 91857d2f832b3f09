"""Turn a ``SensorSnapshot`` into world poses of everything a renderer draws.

Bodies are numbered once: robot links first (in mesh order), then the scene objects (in ``ObjectSpec`` order),
then the floor. Renderers upload the (B, 4, 4) array as-is, so one FK call poses the whole frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

from teleop_studio.errors import RendererError
from teleop_studio.geometry import transform_from_pos_quat_wxyz
from teleop_studio.robot.description import load_baxter
from teleop_studio.robot.fast_kinematics import NumpyTreeKinematics
from teleop_studio.sensors._cameras import CameraSpec
from teleop_studio.types import ObjectSpec, SensorSnapshot

FLOOR_HALF_SIZE_M = 6.0
FLOOR_RGB = (0.62, 0.60, 0.56)


@dataclass(frozen=True)
class PosedScene:
    """World poses for one snapshot."""

    snapshot: SensorSnapshot
    T_world_bodies: np.ndarray  # (B, 4, 4) float64: links, objects, floor
    T_world_links: dict[str, np.ndarray]  # every URDF link, (4, 4)


def primitive_mesh(spec: ObjectSpec) -> trimesh.Trimesh:
    """The object's shape in its own frame, centred like pybullet's collision shapes."""
    size = spec.size_m
    if spec.shape == "box":
        return trimesh.creation.box(extents=[2.0 * s for s in size[:3]])
    if spec.shape == "cylinder":
        return trimesh.creation.cylinder(radius=size[0], height=size[1], sections=32)
    if spec.shape == "sphere":
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    raise RendererError(f"object {spec.name!r} has shape {spec.shape!r}; choose one of box, cylinder, sphere")


def floor_mesh() -> trimesh.Trimesh:
    s = FLOOR_HALF_SIZE_M
    vertices = np.array([[-s, -s, 0.0], [s, -s, 0.0], [s, s, 0.0], [-s, s, 0.0]])
    return trimesh.Trimesh(vertices, np.array([[0, 1, 2], [0, 2, 3]]), process=False)


class ScenePoser:
    """FK plus object poses -> body transforms; one instance per renderer process."""

    def __init__(self, link_names: Sequence[str], objects: Sequence[ObjectSpec]):
        self._kinematics = NumpyTreeKinematics(load_baxter().source_urdf.read_text())
        missing = sorted(set(link_names) - set(self._kinematics.link_names))
        if missing:
            raise RendererError(f"mesh links {missing} are not in the kinematic tree; rebuild the mesh cache")
        self.link_names = tuple(dict.fromkeys(link_names))  # unique, in first-seen order
        self.n_objects = len(objects)
        self.body_count = len(self.link_names) + self.n_objects + 1

    def pose(self, snapshot: SensorSnapshot) -> PosedScene:
        T_world_base = np.asarray(snapshot.T_world_base, dtype=np.float64)
        object_poses = np.asarray(snapshot.object_poses, dtype=np.float64).reshape(-1, 7)
        assert T_world_base.shape == (4, 4), T_world_base.shape
        if len(object_poses) != self.n_objects:
            raise RendererError(
                f"snapshot has {len(object_poses)} object poses but the renderer was built for {self.n_objects}; "
                "build the sensor rig with the same ObjectSpec list as the world"
            )
        T_base_links = self._kinematics.link_transforms(snapshot.joint_positions)
        T_world_links = {name: T_world_base @ T for name, T in T_base_links.items()}
        bodies = np.empty((self.body_count, 4, 4))
        if self.link_names:
            bodies[: len(self.link_names)] = [T_world_links[n] for n in self.link_names]
        if self.n_objects:
            bodies[len(self.link_names) : -1] = transform_from_pos_quat_wxyz(object_poses[:, :3], object_poses[:, 3:])
        bodies[-1] = np.eye(4)
        return PosedScene(snapshot, bodies, T_world_links)

    @staticmethod
    def T_world_optical(scene: PosedScene, camera: CameraSpec) -> np.ndarray:
        """(4, 4) world pose of the camera's optical frame."""
        return scene.T_world_links[camera.link] @ camera.T_link_optical
