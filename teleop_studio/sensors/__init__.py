"""The robot's sensors: a Kinect v1 on the head (RGB point cloud in the base frame) and two wrist cameras.

Rendering runs in a worker process (``SensorRig``) with headless OpenGL (EGL, llvmpipe on CPU-only
machines), falling back to pybullet's TinyRenderer when EGL is unavailable.
"""

from teleop_studio.sensors._backend import RendererBackend
from teleop_studio.sensors._bench import SensorBenchResult, bench_sensors
from teleop_studio.sensors._cameras import (
    KINECT_INTRINSICS,
    WRIST_INTRINSICS,
    CameraSpec,
    head_camera_spec,
    wrist_camera_spec,
)
from teleop_studio.sensors._fidelity import DepthFidelity, compare_depth, exact_robot_depth
from teleop_studio.sensors._kinect import CloudProjector, KinectModel, KinectNoise
from teleop_studio.sensors._meshes import DEFAULT_MESH_RATIO, RobotMeshes, load_robot_meshes
from teleop_studio.sensors._rig import SensorRig, SensorRigConfig

__all__ = [
    "DEFAULT_MESH_RATIO",
    "KINECT_INTRINSICS",
    "WRIST_INTRINSICS",
    "CameraSpec",
    "CloudProjector",
    "DepthFidelity",
    "KinectModel",
    "KinectNoise",
    "RendererBackend",
    "RobotMeshes",
    "SensorBenchResult",
    "SensorRig",
    "SensorRigConfig",
    "bench_sensors",
    "compare_depth",
    "exact_robot_depth",
    "head_camera_spec",
    "load_robot_meshes",
    "wrist_camera_spec",
]
