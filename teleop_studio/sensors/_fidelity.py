"""How far the simplified-mesh depth is from the truth: an exact ray cast of the full-resolution meshes.

Measured on robot pixels only (objects and floor are exact primitives in both), before the Kinect noise, over
the pixels that both the renderer and the ray cast see as robot; silhouette disagreements are reported apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from teleop_studio.sensors._cameras import head_camera_spec, pixel_rays
from teleop_studio.sensors._meshes import load_robot_meshes
from teleop_studio.sensors._scene import ScenePoser
from teleop_studio.types import SensorSnapshot


@dataclass(frozen=True)
class DepthFidelity:
    mean_abs_error_mm: float
    median_abs_error_mm: float
    compared_pixels: int
    silhouette_mismatch_fraction: float  # robot pixels seen by only one of the two


def exact_robot_depth(snapshot: SensorSnapshot) -> np.ndarray:
    """(H, W) float32 head-camera z of the full-resolution robot meshes by ray casting (0 = miss)."""
    meshes = load_robot_meshes(1.0)
    poser = ScenePoser(meshes.link_names, ())
    scene = poser.pose(
        SensorSnapshot(snapshot.sim_time_s, snapshot.T_world_base, snapshot.joint_positions, np.zeros((0, 7)))
    )
    camera = head_camera_spec()
    T_optical_world = np.linalg.inv(poser.T_world_optical(scene, camera))
    parts = []
    for link, v, f in zip(meshes.link_names, meshes.vertices_link_m, meshes.faces, strict=True):
        T = T_optical_world @ scene.T_world_links[link]  # mesh straight into the optical frame
        parts.append(trimesh.Trimesh(v @ T[:3, :3].T + T[:3, 3], f, process=False))
    robot = trimesh.util.concatenate(parts)
    assert isinstance(robot, trimesh.Trimesh), type(robot)
    k = camera.intrinsics
    rays = pixel_rays(k).astype(np.float64)  # (HW, 3), z = 1
    directions = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    # Start on the near plane, as the rasterizer clips there: the head's own shell is within 5 cm of the lens.
    hits, ray_index, _ = robot.ray.intersects_location(rays * k.near_m, directions, multiple_hits=False)
    depth = np.zeros(k.width_px * k.height_px, dtype=np.float32)
    depth[ray_index] = hits[:, 2]  # optical z of the first hit
    return depth.reshape(k.height_px, k.width_px)


def compare_depth(rendered: np.ndarray, exact: np.ndarray) -> DepthFidelity:
    assert rendered.shape == exact.shape, (rendered.shape, exact.shape)
    both = (rendered > 0) & (exact > 0)
    either = (rendered > 0) | (exact > 0)
    error_mm = np.abs(rendered[both] - exact[both]).astype(np.float64) * 1e3
    return DepthFidelity(
        mean_abs_error_mm=float(error_mm.mean()) if error_mm.size else float("nan"),
        median_abs_error_mm=float(np.median(error_mm)) if error_mm.size else float("nan"),
        compared_pixels=int(both.sum()),
        silhouette_mismatch_fraction=float((either & ~both).sum() / max(int(either.sum()), 1)),
    )
