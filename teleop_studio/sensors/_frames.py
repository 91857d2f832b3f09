"""Worker-side frame production: pose the snapshot, render, add Kinect noise, back-project, publish."""

from __future__ import annotations

import time

import numpy as np

from teleop_studio.robot.description import ARM_SIDES
from teleop_studio.sensors._backend import make_renderer
from teleop_studio.sensors._cameras import all_wrist_specs, head_camera_spec
from teleop_studio.sensors._kinect import CloudProjector, KinectNoise
from teleop_studio.sensors._layout import SLOTS, layout, unpack_snapshot
from teleop_studio.sensors._meshes import load_robot_meshes
from teleop_studio.sensors._scene import PosedScene, ScenePoser
from teleop_studio.sensors._shm import SharedArrays, seqlock_read, seqlock_write
from teleop_studio.sensors._worker import WorkerConfig


class FrameWriter:
    """Owns the renderer and every per-frame buffer, so steady-state frames allocate almost nothing."""

    def __init__(self, config: WorkerConfig):
        self._config = config
        self._shm = SharedArrays(layout(len(config.joint_names), len(config.objects)), name=config.shm_name)
        link_names = load_robot_meshes(config.mesh_ratio).link_names if config.backend != "pybullet" else ()
        self._poser = ScenePoser(link_names, config.objects)
        self._renderer, self.fallback_reason = make_renderer(
            config.backend, (config.mesh_ratio, config.coarse_mesh_ratio), self._poser.link_names, config.objects
        )
        self.backend = self._renderer.name
        self._head = head_camera_spec()
        self._wrists = all_wrist_specs()
        assert tuple(s.link for s in self._wrists) == tuple(f"{side}_hand_camera_link" for side in ARM_SIDES)
        k = self._head.intrinsics
        self._noise = KinectNoise((k.height_px, k.width_px), config.kinect, seed=config.seed)
        self._projector = CloudProjector(k)
        self._head_rgba = np.zeros((k.height_px, k.width_px, 4), np.uint8)
        self._head_clean = np.zeros((k.height_px, k.width_px), np.float32)
        kw = self._wrists[0].intrinsics
        self._wrist_depth = np.zeros((kw.height_px, kw.width_px), np.float32)
        self._frames = {"head": 0, "wrist": 0}
        self._posed: tuple[int, PosedScene] | None = None

    def snapshot_seq(self) -> int:
        return int(self._shm["snap_seq"][0])

    def _scene(self) -> tuple[PosedScene, float]:
        """Pose the newest snapshot once; head and wrists rendered from it share the FK."""
        t0 = time.perf_counter()
        seq, flat = seqlock_read(self._shm["snap_seq"], self._shm["snap"].copy)
        if self._posed is None or self._posed[0] != seq:
            self._posed = (seq, self._poser.pose(unpack_snapshot(flat, self._config.joint_names)))
        return self._posed[1], (time.perf_counter() - t0) * 1e3

    def render_head(self) -> int:
        scene, pose_ms = self._scene()
        shm, frame = self._shm, self._frames["head"] + 1
        slot = frame % SLOTS
        T_world_optical = self._poser.T_world_optical(scene, self._head)
        T_base_optical = np.linalg.inv(scene.snapshot.T_world_base) @ T_world_optical

        def write() -> None:
            t0 = time.perf_counter()
            self._renderer.render(self._head.intrinsics, T_world_optical, scene, self._head_rgba, self._head_clean)
            t1 = time.perf_counter()
            depth = self._noise.apply(self._head_clean, shm[f"head_depth{slot}"])
            t2 = time.perf_counter()
            n = self._projector.project_into(
                depth, self._head_rgba, T_base_optical, shm[f"head_points{slot}"], shm[f"head_colors{slot}"]
            )
            t3 = time.perf_counter()
            shm[f"head_meta{slot}"][:] = (frame, n, self._posed[0] if self._posed else -1)
            shm[f"head_times{slot}"][:] = (
                scene.snapshot.sim_time_s,
                pose_ms,
                (t1 - t0) * 1e3,
                (t2 - t1) * 1e3,
                (t3 - t2) * 1e3,
            )

        seqlock_write(shm[f"head_seq{slot}"], write)
        self._frames["head"] = frame
        shm["head_published"][0] = frame
        return frame

    def render_wrists(self) -> int:
        scene, pose_ms = self._scene()
        shm, frame = self._shm, self._frames["wrist"] + 1
        slot = frame % SLOTS

        def write() -> None:
            t0 = time.perf_counter()
            rgba = shm[f"wrist_rgba{slot}"]
            for i, camera in enumerate(self._wrists):
                T_world_optical = self._poser.T_world_optical(scene, camera)
                self._renderer.render(
                    camera.intrinsics, T_world_optical, scene, rgba[i], self._wrist_depth, coarse=True
                )
            shm[f"wrist_meta{slot}"][:] = (frame, 0, self._posed[0] if self._posed else -1)
            shm[f"wrist_times{slot}"][:] = (scene.snapshot.sim_time_s, pose_ms, (time.perf_counter() - t0) * 1e3)

        seqlock_write(shm[f"wrist_seq{slot}"], write)
        self._frames["wrist"] = frame
        shm["wrist_published"][0] = frame
        return frame

    def clean_head_depth(self, robot_only: bool) -> np.ndarray:
        """Noise-free head depth (H, W) float32 of the newest snapshot; for fidelity checks, not streaming."""
        scene, _ = self._scene()
        out = np.zeros_like(self._head_clean)
        rgba = np.zeros_like(self._head_rgba)
        self._renderer.render(
            self._head.intrinsics, self._poser.T_world_optical(scene, self._head), scene, rgba, out, robot_only
        )
        return out

    def close(self) -> None:
        self._renderer.release()
        self._shm.close()
