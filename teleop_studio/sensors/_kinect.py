"""Kinect v1 depth model and the back-projection of its depth image to a coloured cloud in the base frame.

The noise lives in disparity space, as in the device: the structured-light matcher reports disparity in
1/8 px steps (11 bits), so depth quantization grows with z^2. Gaussian noise is added to disparity with the
sigma that reproduces the axial depth noise of Nguyen, Izadi & Lovell (2012): 0.0012 + 0.0019 (z - 0.4)^2 m.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from teleop_studio.errors import RendererError
from teleop_studio.sensors._cameras import pixel_rays
from teleop_studio.types import CameraIntrinsics, PointCloud


@dataclass(frozen=True)
class KinectModel:
    """Sensor constants of a Kinect v1 depth stream."""

    baseline_m: float = 0.075
    focal_px: float = 580.0
    subpixel_steps: int = 8  # disparity LSB = 1/8 px
    disparity_bits: int = 11
    min_range_m: float = 0.4
    max_range_m: float = 4.5

    def __post_init__(self) -> None:
        if not (0.0 < self.min_range_m < self.max_range_m and self.baseline_m > 0 and self.focal_px > 0):
            raise RendererError(f"invalid Kinect constants {self}; need 0 < min_range < max_range, baseline > 0")

    @property
    def fb_px_m(self) -> float:
        return self.focal_px * self.baseline_m

    def depth_sigma_m(self, z_m: np.ndarray) -> np.ndarray:
        return 0.0012 + 0.0019 * (np.asarray(z_m) - 0.4) ** 2


class KinectNoise:
    """Applies ``KinectModel`` to clean depth images, reusing its buffers frame after frame.

    Drawing 300k normals costs ~3 ms per frame, a tenth of the frame budget, so a bank of two frames' worth
    is drawn once from the seeded generator and each frame reads it at a fresh random offset: per-pixel noise
    is still independent from frame to frame in practice, and runs reproduce exactly for one seed.
    """

    def __init__(self, shape: tuple[int, int], model: KinectModel | None = None, seed: int = 0):
        self.model = model or KinectModel()
        self.shape = shape
        self._rng = np.random.default_rng(seed)
        n = shape[0] * shape[1]
        self._bank = self._rng.standard_normal(2 * n, dtype=np.float32)
        self._disparity = np.empty(n, dtype=np.float32)
        self._sigma = np.empty(n, dtype=np.float32)

    def apply(self, depth_m: np.ndarray, out: np.ndarray) -> np.ndarray:
        """(H, W) float32 clean depth (0 = no return) -> ``out`` (H, W) float32 Kinect depth, 0 where invalid."""
        assert depth_m.shape == self.shape and out.shape == self.shape, (depth_m.shape, out.shape, self.shape)
        m, z, d, s = self.model, depth_m.reshape(-1), self._disparity, self._sigma
        fb, steps = np.float32(m.fb_px_m), np.float32(m.subpixel_steps)
        valid = (z >= m.min_range_m) & (z <= m.max_range_m)
        np.maximum(z, np.float32(1e-3), out=s)
        np.divide(fb, s, out=d)  # disparity in px
        # sigma_d = |dd/dz| sigma_z = fb / z^2 * sigma_z
        sigma_d = (fb / (s * s)) * (np.float32(0.0012) + np.float32(0.0019) * (s - np.float32(0.4)) ** 2)
        start = int(self._rng.integers(0, len(self._bank) - len(z)))
        d += sigma_d * self._bank[start : start + len(z)]
        np.multiply(d, steps, out=d)
        np.rint(d, out=d)
        max_code = np.float32(2**m.disparity_bits - 1)
        valid &= (d >= 1.0) & (d <= max_code)
        np.divide(fb * steps, np.maximum(d, np.float32(1.0)), out=d)  # back to metres
        flat = out.reshape(-1)
        flat[:] = np.where(valid, d, np.float32(0.0))
        return out


class CloudProjector:
    """Back-projects depth + colour to points in the robot base frame with precomputed pixel rays."""

    def __init__(self, intrinsics: CameraIntrinsics):
        self.intrinsics = intrinsics
        self.pixel_count = intrinsics.width_px * intrinsics.height_px
        self._rays = pixel_rays(intrinsics)  # (H*W, 3), z = 1
        self._cam_points = np.zeros((self.pixel_count, 3), dtype=np.float32)
        self._base_points = np.zeros((self.pixel_count, 1, 3), dtype=np.float32)

    def project_into(
        self,
        depth_m: np.ndarray,
        rgba: np.ndarray,
        T_base_optical: np.ndarray,
        points_out: np.ndarray,
        colors_out: np.ndarray,
    ) -> int:
        """Write the valid pixels' points ((H*W, 3) float32, base frame) and RGBA ((H*W, 4) uint8); return N.

        Buffer-filling, because the rig writes straight into shared memory. Every temporary is preallocated:
        fresh multi-megabyte arrays cost more in page faults than the arithmetic. The rigid transform runs
        densely through ``cv2.transform`` (SIMD) and only then are the valid rows gathered with ``np.take``
        (~5x faster than fancy indexing).
        """
        k = self.intrinsics
        assert depth_m.shape == (k.height_px, k.width_px) and depth_m.dtype == np.float32, depth_m.shape
        assert rgba.shape == (k.height_px, k.width_px, 4) and rgba.dtype == np.uint8, rgba.shape
        assert points_out.shape == (self.pixel_count, 3) and colors_out.shape == (self.pixel_count, 4)
        assert T_base_optical.shape == (4, 4), T_base_optical.shape
        z = depth_m.reshape(-1)
        index = np.flatnonzero(z > 0)  # a bool mask first: flatnonzero on floats is 4x slower
        n = len(index)
        cam = self._cam_points  # (HW, 3) optical-frame points, z * (x', y', 1)
        np.multiply(self._rays[:, 0], z, out=cam[:, 0])
        np.multiply(self._rays[:, 1], z, out=cam[:, 1])
        cam[:, 2] = z
        cv2.transform(cam.reshape(-1, 1, 3), T_base_optical[:3].astype(np.float32), dst=self._base_points)
        np.take(self._base_points.reshape(-1, 3), index, axis=0, out=points_out[:n])
        colors_u32 = colors_out.reshape(-1).view(np.uint32)  # one 4-byte gather per pixel instead of three
        np.take(rgba.reshape(-1).view(np.uint32), index, out=colors_u32[:n])
        return n

    def project(
        self, depth_m: np.ndarray, rgba: np.ndarray, T_base_optical: np.ndarray, sim_time_s: float
    ) -> PointCloud:
        """Allocating convenience form of :meth:`project_into`: (H, W) depth, (H, W, 4) RGBA -> ``PointCloud``."""
        points = np.empty((self.pixel_count, 3), dtype=np.float32)
        colors = np.empty((self.pixel_count, 4), dtype=np.uint8)
        n = self.project_into(depth_m, rgba, T_base_optical, points, colors)
        return PointCloud(points[:n].copy(), np.ascontiguousarray(colors[:n, :3]), sim_time_s)
