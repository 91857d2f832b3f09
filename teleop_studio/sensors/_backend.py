"""The renderer interface and the backend choice (EGL first, pybullet's TinyRenderer as the fallback)."""

from __future__ import annotations

import abc
import warnings
from collections.abc import Sequence
from typing import Literal

import numpy as np

from teleop_studio.errors import RendererError
from teleop_studio.sensors._scene import PosedScene
from teleop_studio.types import CameraIntrinsics, ObjectSpec

RendererBackend = Literal["auto", "egl", "pybullet"]
BACKENDS: tuple[RendererBackend, ...] = ("auto", "egl", "pybullet")
EGL_PACKAGES = "libegl1 libgl1-mesa-dri libegl-mesa0"


class SensorRenderer(abc.ABC):
    """Draws a posed scene from one camera into caller-owned buffers."""

    name: str

    @abc.abstractmethod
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
        """Fill ``rgba_out`` (H, W, 4) uint8 and ``depth_out`` (H, W) float32 optical-frame z in m (0 = no hit).

        ``robot_only`` leaves out objects and floor; the fidelity check uses it to isolate robot pixels.
        ``coarse`` allows a lower-detail robot: RGB-only views have no depth budget to meet.
        """

    @abc.abstractmethod
    def release(self) -> None:
        """Free native resources (GL context, pybullet client)."""


def make_renderer(
    backend: RendererBackend,
    mesh_ratios: tuple[float, float],
    link_order: Sequence[str],
    objects: Sequence[ObjectSpec],
) -> tuple[SensorRenderer, str | None]:
    """Build the requested renderer with (fine, coarse) robot mesh ratios; returns it and, when ``auto`` fell
    back, the reason to warn about."""
    if backend not in BACKENDS:
        raise RendererError(f"unknown renderer backend {backend!r}; choose one of {list(BACKENDS)}")
    if backend in ("auto", "egl"):
        from teleop_studio.sensors._gl_renderer import GlRenderer
        from teleop_studio.sensors._meshes import load_robot_meshes

        try:
            fine, coarse = (load_robot_meshes(r) for r in mesh_ratios)
            return GlRenderer(fine, link_order, objects, coarse), None
        except RendererError as exc:
            if backend == "egl":
                raise
            reason = (
                f"EGL rendering is unavailable ({exc}); falling back to pybullet's TinyRenderer, which is far "
                f"slower. Install the Debian packages {EGL_PACKAGES} for the fast path."
            )
    else:
        reason = None
    from teleop_studio.sensors._pybullet_renderer import PybulletRenderer

    return PybulletRenderer(objects), reason


def warn_fallback(reason: str) -> None:
    warnings.warn(reason, RuntimeWarning, stacklevel=3)
