"""Where Baxter's cameras sit and what they see: intrinsics plus the optical frame on a URDF link.

Optical frames follow the ROS convention (x right, y down, z forward). Checked by rendering: the hand camera
links already use it (+z runs along the gripper). ``head_camera_link`` has +z forward but x left and y up
(a raw render comes out upside down), and it looks only 10 deg below the horizon, which misses the table;
the Kinect is therefore modelled as mounted on the head, turned 180 deg about z and pitched a further
45 deg down so the workspace in front of the robot fills its view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from teleop_studio.robot.description import ARM_SIDES, ArmSide, load_baxter
from teleop_studio.types import CameraIntrinsics


@dataclass(frozen=True)
class CameraSpec:
    """One simulated camera: a name, the link it rides on and its pinhole model."""

    name: str
    link: str
    intrinsics: CameraIntrinsics
    T_link_optical: np.ndarray = field(default_factory=lambda: np.eye(4))  # (4, 4)

    def __post_init__(self) -> None:
        assert self.T_link_optical.shape == (4, 4), self.T_link_optical.shape


def intrinsics_from_hfov(
    width_px: int, height_px: int, hfov_deg: float, near_m: float, far_m: float
) -> CameraIntrinsics:
    """Square-pixel pinhole with the principal point at the image centre."""
    f = (width_px / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    return CameraIntrinsics(width_px, height_px, f, f, (width_px - 1) / 2.0, (height_px - 1) / 2.0, near_m, far_m)


# Kinect v1 depth camera: 580 px focal length at 640x480 (~58 deg horizontal). The near plane is well inside
# the Kinect's 0.4 m minimum range so that close surfaces occlude (and come out invalid) instead of vanishing.
KINECT_INTRINSICS = CameraIntrinsics(640, 480, 580.0, 580.0, 319.5, 239.5, near_m=0.05, far_m=8.0)
# Baxter's hand cameras stream 320x200 for teleoperation; 65 deg matches their lens at that crop.
WRIST_INTRINSICS = intrinsics_from_hfov(320, 200, 65.0, near_m=0.01, far_m=8.0)


KINECT_MOUNT_PITCH_DOWN_RAD = math.radians(45.0)


def _kinect_mount() -> np.ndarray:
    c, s = math.cos(KINECT_MOUNT_PITCH_DOWN_RAD), math.sin(KINECT_MOUNT_PITCH_DOWN_RAD)
    flip_z = np.diag([-1.0, -1.0, 1.0, 1.0])  # link x left / y up -> optical x right / y down
    pitch_down = np.array([[1, 0, 0, 0], [0, c, s, 0], [0, -s, c, 0], [0, 0, 0, 1.0]])  # z tilts toward +y
    return flip_z @ pitch_down


def head_camera_spec() -> CameraSpec:
    return CameraSpec("head", load_baxter().head_camera_link, KINECT_INTRINSICS, _kinect_mount())


def wrist_camera_spec(side: ArmSide) -> CameraSpec:
    return CameraSpec(f"{side}_wrist", load_baxter().arm(side).hand_camera_link, WRIST_INTRINSICS)


def all_wrist_specs() -> tuple[CameraSpec, ...]:
    return tuple(wrist_camera_spec(side) for side in ARM_SIDES)


def projection_from_intrinsics(k: CameraIntrinsics) -> np.ndarray:
    """(4, 4) OpenGL clip matrix for points in the optical frame (x right, y down, z forward).

    Rows come out top first: framebuffer row 0 holds image row v=0, so ``fbo.read`` needs no flip. OpenCV puts
    pixel centres at integer coordinates and GL at +0.5, hence the half-pixel shift.
    """
    w, h, n, f = k.width_px, k.height_px, k.near_m, k.far_m
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * k.fx_px / w
    P[0, 2] = 2.0 * (k.cx_px + 0.5) / w - 1.0
    P[1, 1] = 2.0 * k.fy_px / h
    P[1, 2] = 2.0 * (k.cy_px + 0.5) / h - 1.0
    P[2, 2] = (f + n) / (f - n)
    P[2, 3] = -2.0 * f * n / (f - n)
    P[3, 2] = 1.0
    return P


def pixel_rays(k: CameraIntrinsics) -> np.ndarray:
    """(H*W, 3) float32 ray directions in the optical frame with z = 1, row-major like the images."""
    u, v = np.meshgrid(np.arange(k.width_px, dtype=np.float32), np.arange(k.height_px, dtype=np.float32))
    rays = np.stack([(u - k.cx_px) / k.fx_px, (v - k.cy_px) / k.fy_px, np.ones_like(u)], axis=-1)
    return rays.reshape(-1, 3).astype(np.float32)
