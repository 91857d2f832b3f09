"""The shared-memory layout both sides of the rig agree on: one snapshot slot, double-buffered frames.

Frame ``m`` of a stream goes to slot ``m % 2`` and ``*_published`` then becomes ``m``, so the slot a reader
copies is never the one the worker is filling unless the reader is a whole frame late (the seqlock catches it).
"""

from __future__ import annotations

import numpy as np

from teleop_studio.errors import RendererError
from teleop_studio.sensors._cameras import KINECT_INTRINSICS, WRIST_INTRINSICS
from teleop_studio.sensors._shm import ArraySpec
from teleop_studio.types import SensorSnapshot

SLOTS = 2
WRIST_COUNT = 2
HEAD_STAGES = ("pose", "head_render", "head_noise", "head_cloud")
WRIST_STAGES = ("pose", "wrist_render")


def snapshot_size(n_joints: int, n_objects: int) -> int:
    return 1 + 16 + n_joints + 7 * n_objects


def layout(n_joints: int, n_objects: int) -> tuple[ArraySpec, ...]:
    h, w = KINECT_INTRINSICS.height_px, KINECT_INTRINSICS.width_px
    wh, ww = WRIST_INTRINSICS.height_px, WRIST_INTRINSICS.width_px
    specs = [
        ArraySpec("snap_seq", (1,), "i8"),
        ArraySpec("snap", (snapshot_size(n_joints, n_objects),), "f8"),
        ArraySpec("head_published", (1,), "i8"),
        ArraySpec("wrist_published", (1,), "i8"),
    ]
    for k in range(SLOTS):
        specs += [
            ArraySpec(f"head_seq{k}", (1,), "i8"),
            ArraySpec(f"head_meta{k}", (3,), "i8"),  # frame id, point count, snapshot seq
            ArraySpec(f"head_times{k}", (1 + len(HEAD_STAGES),), "f8"),  # sim time, stage ms
            ArraySpec(f"head_depth{k}", (h, w), "f4"),
            ArraySpec(f"head_points{k}", (h * w, 3), "f4"),
            ArraySpec(f"head_colors{k}", (h * w, 4), "u1"),
            ArraySpec(f"wrist_seq{k}", (1,), "i8"),
            ArraySpec(f"wrist_meta{k}", (3,), "i8"),  # frame id, unused, snapshot seq
            ArraySpec(f"wrist_times{k}", (1 + len(WRIST_STAGES),), "f8"),
            ArraySpec(f"wrist_rgba{k}", (WRIST_COUNT, wh, ww, 4), "u1"),
        ]
    return tuple(specs)


def pack_snapshot(snapshot: SensorSnapshot, joint_names: tuple[str, ...], out: np.ndarray) -> None:
    """Flatten into ``out``: sim time, T_world_base (16), joints in ``joint_names`` order (missing = 0), poses."""
    T = np.asarray(snapshot.T_world_base, dtype=np.float64)
    poses = np.asarray(snapshot.object_poses, dtype=np.float64).reshape(-1)
    assert T.shape == (4, 4), T.shape
    n_j = len(joint_names)
    if len(out) != 17 + n_j + len(poses):
        built_for = (len(out) - 17 - n_j) // 7
        raise RendererError(
            f"snapshot has {len(poses) // 7} object poses but the rig was built for {built_for}; "
            "build the rig with the world's ObjectSpec list"
        )
    out[0] = snapshot.sim_time_s
    out[1:17] = T.reshape(-1)
    q = snapshot.joint_positions
    out[17 : 17 + n_j] = [q.get(name, 0.0) for name in joint_names]
    out[17 + n_j :] = poses


def unpack_snapshot(flat: np.ndarray, joint_names: tuple[str, ...]) -> SensorSnapshot:
    n_j = len(joint_names)
    return SensorSnapshot(
        sim_time_s=float(flat[0]),
        T_world_base=flat[1:17].reshape(4, 4).copy(),
        joint_positions=dict(zip(joint_names, flat[17 : 17 + n_j].tolist(), strict=True)),
        object_poses=flat[17 + n_j :].reshape(-1, 7).copy(),
    )
