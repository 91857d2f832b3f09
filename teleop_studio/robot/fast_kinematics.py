"""Plain-numpy forward kinematics for the hot paths: one pose at a time, no torch.

``ArmKinematics``/``TreeKinematics`` (pytorch-kinematics) are the batched reference and win at batch
sizes of hundreds; for a single pose their per-call overhead (~0.4 ms per arm, ~2 ms for the whole tree)
dominates. The control loop's IK (per arm, several times a tick), the console (all links at 20 Hz) and the
renderer process (all links, up to 55 times a second, without importing torch) use these instead.
Tests pin both to pytorch-kinematics within 1e-6.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from teleop_studio.geometry import rpy_to_matrix
from teleop_studio.robot.description import ArmSpec, BaxterDescription


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    kind: str  # revolute, continuous, prismatic, fixed
    parent: str
    child: str
    T_parent_joint: np.ndarray  # (4, 4)
    axis: np.ndarray  # (3,) unit


def parse_joints(urdf_text: str) -> list[UrdfJoint]:
    """The robot's top-level ``<joint>`` elements (not those inside ``<transmission>``)."""
    return [_parse_joint(j) for j in ET.fromstring(urdf_text).findall("joint")]


def rotation_about(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """4x4 rotation by ``angle_rad`` about a unit ``axis`` (Rodrigues)."""
    x, y, z = float(axis[0]), float(axis[1]), float(axis[2])
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    C = 1.0 - c
    return np.array(
        [
            [c + x * x * C, x * y * C - z * s, x * z * C + y * s, 0.0],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s, 0.0],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def _joint_motion(joint: UrdfJoint, q: float) -> np.ndarray | None:
    if not q:
        return None
    if joint.kind in ("revolute", "continuous"):
        return rotation_about(joint.axis, q)
    if joint.kind == "prismatic":
        M = np.eye(4)
        M[:3, 3] = joint.axis * q
        return M
    return None


class NumpyTreeKinematics:
    """Same contract as ``TreeKinematics.link_transforms``: joint angles by name (missing = 0) -> T_base_link."""

    def __init__(self, urdf_text: str):
        joints = parse_joints(urdf_text)
        children = {j.child for j in joints}
        links = [link.get("name", "") for link in ET.fromstring(urdf_text).findall("link")]
        self.root_link = next(name for name in links if name not in children)
        by_parent: dict[str, list[UrdfJoint]] = {}
        for j in joints:
            by_parent.setdefault(j.parent, []).append(j)
        self._order: list[UrdfJoint] = []  # parents before children
        stack = [self.root_link]
        while stack:
            link = stack.pop()
            for j in by_parent.get(link, []):
                self._order.append(j)
                stack.append(j.child)
        self.link_names = (self.root_link, *(j.child for j in self._order))

    def link_transforms(self, q_by_name: dict[str, float]) -> dict[str, np.ndarray]:
        frames = {self.root_link: np.eye(4)}
        for j in self._order:
            T = frames[j.parent] @ j.T_parent_joint
            motion = _joint_motion(j, q_by_name.get(j.name, 0.0))
            frames[j.child] = T if motion is None else T @ motion
        return frames


@dataclass(frozen=True)
class FoldedArmChain:
    """One arm from the base to its tool tip as seven "fixed origin, then rotate about an axis" steps."""

    joint_names: tuple[str, ...]
    origins: tuple[np.ndarray, ...]  # (7,) of (4, 4): fixed joints folded into the next moving joint
    axes: tuple[np.ndarray, ...]  # (7,) of (3,) unit axes in each joint's own frame
    T_last_tip: np.ndarray  # (4, 4) fixed offset from the last moving joint to the tip


def fold_arm_chain(description: BaxterDescription, spec: ArmSpec) -> FoldedArmChain:
    by_child = {j.child: j for j in parse_joints(description.source_urdf.read_text())}
    chain, link = [], spec.ee_link
    while link != description.base_link:
        chain.append(by_child[link])
        link = by_child[link].parent
    origins, axes, names = [], [], []
    pending = np.eye(4)
    for joint in reversed(chain):
        pending = pending @ joint.T_parent_joint
        if joint.kind in ("revolute", "continuous"):
            origins.append(pending)
            axes.append(joint.axis)
            names.append(joint.name)
            pending = np.eye(4)
    assert tuple(names) == spec.joint_names, (names, spec.joint_names)
    return FoldedArmChain(tuple(names), tuple(origins), tuple(axes), pending)


class SerialChainFk:
    """FK and geometric Jacobian (base frame, linear rows first) of one arm's tool tip.

    Fixed joints are folded into the next moving joint's origin at construction, so a call is seven
    "origin, then rotate about the axis" steps and one fixed tip offset: ~40 us instead of ~200 us.
    """

    def __init__(self, description: BaxterDescription, spec: ArmSpec):
        chain = fold_arm_chain(description, spec)
        self._origins, self._axes, self._T_last_tip = chain.origins, chain.axes, chain.T_last_tip

    def forward_and_jacobian(self, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(7,) joints -> T_base_tip (4, 4) and J (6, 7)."""
        assert q_rad.shape == (7,), q_rad.shape
        T = np.eye(4)
        origins, axes = np.empty((7, 3)), np.empty((7, 3))
        for i in range(7):
            T = T @ self._origins[i]
            origins[i], axes[i] = T[:3, 3], T[:3, :3] @ self._axes[i]
            T = T @ rotation_about(self._axes[i], float(q_rad[i]))
        T = T @ self._T_last_tip
        r = T[:3, 3] - origins  # (7, 3) joint-to-tip lever arms
        J = np.empty((6, 7))
        J[0] = axes[:, 1] * r[:, 2] - axes[:, 2] * r[:, 1]  # axes x r, written out: np.cross costs ~30 us
        J[1] = axes[:, 2] * r[:, 0] - axes[:, 0] * r[:, 2]
        J[2] = axes[:, 0] * r[:, 1] - axes[:, 1] * r[:, 0]
        J[3:] = axes.T
        return T, J


def _parse_joint(element: ET.Element) -> UrdfJoint:
    origin = element.find("origin")
    T = np.eye(4)
    if origin is not None:
        T[:3, :3] = rpy_to_matrix(np.array([float(v) for v in origin.get("rpy", "0 0 0").split()]))
        T[:3, 3] = [float(v) for v in origin.get("xyz", "0 0 0").split()]
    axis_el = element.find("axis")
    axis = np.array([float(v) for v in (axis_el.get("xyz", "1 0 0") if axis_el is not None else "1 0 0").split()])
    parent, child = element.find("parent"), element.find("child")
    assert parent is not None and child is not None, element.get("name")
    return UrdfJoint(
        element.get("name", ""),
        element.get("type", "fixed"),
        parent.get("link", ""),
        child.get("link", ""),
        T,
        axis / np.linalg.norm(axis),
    )
