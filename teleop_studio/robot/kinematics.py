"""Batched forward kinematics and Jacobians of Baxter through pytorch-kinematics.

numpy at the boundary, torch inside: callers pass and receive ``np.ndarray`` and never see a tensor.
Float64 throughout, because the FK-vs-pybullet contract is 0.1 mm and the cost difference is small on CPU.
"""

from __future__ import annotations

import contextlib
import io
from functools import lru_cache

import numpy as np
import pytorch_kinematics as pk
import torch

from teleop_studio.robot.description import ArmSide, BaxterDescription, load_baxter


def _quiet_build(fn, *args, **kwargs):
    # pytorch-kinematics' URDF parser prints a line per unknown tag (Baxter has gazebo extras); keep them off
    # the user's terminal.
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        return fn(*args, **kwargs)


class ArmKinematics:
    """FK and Jacobian of one arm, from the robot's ``base`` frame to any link past the shoulder."""

    def __init__(self, side: ArmSide, description: BaxterDescription | None = None, tip_link: str | None = None):
        self.description = description or load_baxter()
        self.spec = self.description.arm(side)
        self.tip_link = tip_link or self.spec.ee_link
        self._chain = _quiet_build(
            pk.build_serial_chain_from_urdf,
            self.description.source_urdf.read_bytes(),
            end_link_name=self.tip_link,
            root_link_name=self.description.base_link,
        ).to(dtype=torch.float64)
        names = tuple(self._chain.get_joint_parameter_names())
        assert names == self.spec.joint_names, (names, self.spec.joint_names)

    def forward(self, q_rad: np.ndarray) -> np.ndarray:
        """(7,) or (B, 7) joint angles -> (4, 4) or (B, 4, 4) transforms T_base_tip."""
        q, batched = self._as_batch(q_rad)
        with torch.no_grad():
            T = self._chain.forward_kinematics(q).get_matrix().numpy()  # (B, 4, 4)
        return T if batched else T[0]

    def jacobian(self, q_rad: np.ndarray) -> np.ndarray:
        """(7,) or (B, 7) -> (6, 7) or (B, 6, 7) geometric Jacobian in the base frame (linear rows first)."""
        q, batched = self._as_batch(q_rad)
        with torch.no_grad():
            J = self._chain.jacobian(q).numpy()  # (B, 6, 7)
        return J if batched else J[0]

    @staticmethod
    def _as_batch(q_rad: np.ndarray) -> tuple[torch.Tensor, bool]:
        q = np.asarray(q_rad, dtype=np.float64)
        batched = q.ndim == 2
        q2 = q if batched else q[None]
        assert q2.ndim == 2 and q2.shape[1] == 7, f"expected (7,) or (B, 7) joint angles, got {q.shape}"
        return torch.from_numpy(np.ascontiguousarray(q2)), batched


class TreeKinematics:
    """Every link frame of the whole robot at once; the sensor renderer uses it to pose meshes."""

    def __init__(self, description: BaxterDescription | None = None):
        self.description = description or load_baxter()
        self._chain = _quiet_build(pk.build_chain_from_urdf, self.description.source_urdf.read_bytes()).to(
            dtype=torch.float64
        )
        self.joint_names: tuple[str, ...] = tuple(self._chain.get_joint_parameter_names())
        self.link_names: tuple[str, ...] = tuple(self._chain.get_link_names())

    def link_transforms(self, q_by_name: dict[str, float]) -> dict[str, np.ndarray]:
        """Joint angles by name (missing ones are 0) -> 4x4 T_base_link for every link."""
        q = np.array([[q_by_name.get(n, 0.0) for n in self.joint_names]], dtype=np.float64)
        with torch.no_grad():
            frames = self._chain.forward_kinematics(torch.from_numpy(q))
        return {name: tf.get_matrix()[0].numpy() for name, tf in frames.items()}


@lru_cache(maxsize=4)
def arm_kinematics(side: ArmSide) -> ArmKinematics:
    """Shared per-process instance (building a chain parses the URDF)."""
    return ArmKinematics(side)
