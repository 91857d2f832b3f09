"""Sensor rig contract: frames, noise model, fidelity, fallback and worker lifecycle."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from teleop_studio.errors import RendererError
from teleop_studio.robot.description import load_baxter
from teleop_studio.sensors import (
    KINECT_INTRINSICS,
    WRIST_INTRINSICS,
    KinectModel,
    KinectNoise,
    SensorRig,
    SensorRigConfig,
    compare_depth,
    exact_robot_depth,
    load_robot_meshes,
)
from teleop_studio.types import ObjectSpec, SensorSnapshot

BASE_HEIGHT_M = 0.93
CUBE_BASE_M = np.array([0.70, 0.10, -0.20 + 0.025])  # resting on the table top, 0.2 m below the base origin
OBJECTS = (
    ObjectSpec("table", "box", (0.4, 0.6, 0.02), (0.6, 0.4, 0.2, 1.0), (0.75, 0.0, BASE_HEIGHT_M - 0.22)),
    ObjectSpec("cube", "box", (0.025, 0.025, 0.025), (0.1, 0.8, 0.1, 1.0), tuple(CUBE_BASE_M + [0, 0, BASE_HEIGHT_M])),
    ObjectSpec(
        "zone", "cylinder", (0.05, 0.002), (0.2, 0.2, 0.9, 0.5), (0.6, -0.2, BASE_HEIGHT_M - 0.199), collides=False
    ),
)


def make_snapshot(left_offsets_rad: np.ndarray | None = None, sim_time_s: float = 0.0) -> SensorSnapshot:
    baxter = load_baxter()
    q: dict[str, float] = {}
    for side, arm in baxter.arms.items():
        angles = arm.neutral_rad + (left_offsets_rad if side == "left" and left_offsets_rad is not None else 0.0)
        q.update(zip(arm.joint_names, angles.tolist(), strict=True))
    T_world_base = np.eye(4)
    T_world_base[2, 3] = BASE_HEIGHT_M
    poses = np.array([[*o.position_m, *o.quat_wxyz] for o in OBJECTS])
    return SensorSnapshot(sim_time_s, T_world_base, q, poses)


@pytest.fixture(scope="module")
def rig():
    with SensorRig(OBJECTS, SensorRigConfig(backend="egl")) as sensor_rig:
        yield sensor_rig


@pytest.fixture(scope="module")
def frame(rig):
    return rig.render(make_snapshot())


def test_frame_shapes_and_types(frame):
    cloud = frame.head_cloud
    assert cloud is not None and cloud.points_base_m.dtype == np.float32 and cloud.colors_rgb.dtype == np.uint8
    assert cloud.points_base_m.shape == cloud.colors_rgb.shape and cloud.points_base_m.shape[1] == 3
    assert 0 < len(cloud.points_base_m) <= KINECT_INTRINSICS.width_px * KINECT_INTRINSICS.height_px
    assert np.isfinite(cloud.points_base_m).all()
    assert set(frame.wrist_rgb) == {"left", "right"}
    for image in frame.wrist_rgb.values():
        assert image.shape == (WRIST_INTRINSICS.height_px, WRIST_INTRINSICS.width_px, 3) and image.dtype == np.uint8
    assert {"head_render", "head_cloud", "wrist_render"} <= set(frame.render_ms)


def test_cloud_is_in_the_base_frame(frame):
    points, rgb = frame.head_cloud.points_base_m, frame.head_cloud.colors_rgb.astype(int)
    green = (rgb[:, 1] > 2 * rgb[:, 0]) & (rgb[:, 1] > 2 * rgb[:, 2])
    assert green.sum() > 100, "the cube should be in the head camera's view"
    cube = points[green]
    assert np.linalg.norm(np.median(cube, axis=0) - CUBE_BASE_M) < 0.03
    table_top = points[(np.abs(points[:, 0] - 0.75) < 0.3) & (np.abs(points[:, 1]) < 0.5) & (points[:, 2] < -0.15)]
    assert abs(np.median(table_top[:, 2]) - (-0.20)) < 0.01


def test_kinect_noise_grows_with_range_and_is_quantized():
    model = KinectModel()
    noise = KinectNoise((120, 160), model, seed=3)
    spreads = []
    for z in (0.8, 2.0, 3.5):
        out = noise.apply(np.full((120, 160), z, np.float32), np.empty((120, 160), np.float32))
        assert (out > 0).all()
        spreads.append(float(np.std(out)))
        codes = model.fb_px_m * model.subpixel_steps / out  # disparity in 1/8 px units
        assert np.allclose(codes, np.rint(codes), atol=1e-2), "depth must come from integer disparity codes"
        assert abs(np.mean(out) - z) < 0.05 * z
    assert spreads[0] < spreads[1] < spreads[2]
    assert spreads[2] > 0.5 * float(model.depth_sigma_m(3.5))


def test_kinect_invalid_outside_range():
    noise = KinectNoise((4, 4), seed=0)
    depth = np.array([[0.0, 0.2, 0.35, 5.0]] * 4, np.float32)
    out = noise.apply(depth, np.empty_like(depth))
    assert (out == 0).all()


def test_kinect_is_reproducible_for_a_seed():
    depth = np.full((30, 40), 1.5, np.float32)
    a = KinectNoise((30, 40), seed=7).apply(depth, np.empty_like(depth))
    b = KinectNoise((30, 40), seed=7).apply(depth, np.empty_like(depth))
    assert np.array_equal(a, b)


def test_wrist_image_is_not_blank_and_follows_the_arm(rig, frame):
    before = frame.wrist_rgb["left"].astype(np.int16)
    assert before.std() > 10.0
    moved = rig.render(make_snapshot(np.array([0.4, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0])), head=False)
    after = moved.wrist_rgb["left"].astype(np.int16)
    assert np.abs(after - before).mean() > 5.0
    assert np.array_equal(moved.wrist_rgb["right"], frame.wrist_rgb["right"])  # the right arm did not move


def test_head_depth_matches_full_meshes_within_5mm(rig):
    snapshot = make_snapshot()
    fidelity = compare_depth(rig.clean_head_depth(snapshot, robot_only=True), exact_robot_depth(snapshot))
    assert fidelity.compared_pixels > 10_000
    assert fidelity.mean_abs_error_mm < 5.0
    assert fidelity.silhouette_mismatch_fraction < 0.05


def test_streaming_renders_the_newest_snapshot(rig):
    head0, wrist0 = rig.frame_counts()
    rig.start_streaming()
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 0.6:
            rig.publish(make_snapshot(sim_time_s=time.monotonic() - t0))
            time.sleep(1 / 240)
    finally:
        rig.stop_streaming()
    head1, wrist1 = rig.frame_counts()
    assert head1 - head0 >= 5 and wrist1 - wrist0 >= 5
    latest = rig.latest_frame()
    assert latest is not None and latest.sim_time_s > 0.3


def test_mesh_cache_round_trip():
    meshes = load_robot_meshes(0.15)
    full = load_robot_meshes(1.0)
    assert meshes.link_names == full.link_names
    assert 0.1 * full.face_count < meshes.face_count < 0.2 * full.face_count
    assert load_robot_meshes(0.15).face_count == meshes.face_count


def test_numpy_fk_matches_tree_kinematics():
    from teleop_studio.robot.fast_kinematics import NumpyTreeKinematics
    from teleop_studio.robot.kinematics import TreeKinematics

    reference = TreeKinematics()
    ours = NumpyTreeKinematics(load_baxter().source_urdf.read_text())
    rng = np.random.default_rng(0)
    q = {
        name: float(rng.uniform(-0.02, 0.02) if "finger" in name else rng.uniform(-1, 1))
        for name in reference.joint_names
    }
    expected, actual = reference.link_transforms(q), ours.link_transforms(q)
    assert set(expected) == set(actual)
    assert max(np.abs(expected[k] - actual[k]).max() for k in expected) < 1e-6


def test_config_rejects_bad_values():
    with pytest.raises(RendererError, match="choose one of"):
        SensorRigConfig(backend="vulkan")  # type: ignore[arg-type]
    with pytest.raises(RendererError):
        SensorRigConfig(head_hz=0.0)


def test_pybullet_fallback_renders_the_same_scene(rig):
    snapshot = make_snapshot()
    with SensorRig(OBJECTS, SensorRigConfig(backend="pybullet")) as fallback:
        assert fallback.backend == "pybullet"
        frame = fallback.render(snapshot)
        depth = fallback.clean_head_depth(snapshot)
    assert len(frame.head_cloud.points_base_m) > 10_000
    assert frame.wrist_rgb["left"].std() > 10.0
    reference = rig.clean_head_depth(snapshot)
    both = (depth > 0) & (reference > 0)
    assert both.mean() > 0.9 and np.median(np.abs(depth - reference)[both]) < 0.005


@pytest.mark.slow  # a fresh worker process each: ~5 s
def test_auto_falls_back_to_pybullet_with_a_warning(monkeypatch):
    monkeypatch.setenv("__EGL_VENDOR_LIBRARY_FILENAMES", "/nonexistent/egl_vendor.json")  # the worker finds no EGL
    expected = pytest.warns(RuntimeWarning, match="libegl1 libgl1-mesa-dri libegl-mesa0")
    with expected, SensorRig(OBJECTS, SensorRigConfig(backend="auto")) as sensor_rig:
        assert sensor_rig.backend == "pybullet"


@pytest.mark.slow  # a fresh worker process each: ~5 s
def test_forced_egl_without_a_driver_raises(monkeypatch):
    monkeypatch.setenv("__EGL_VENDOR_LIBRARY_FILENAMES", "/nonexistent/egl_vendor.json")
    with pytest.raises(RendererError, match="libegl1"):
        SensorRig(OBJECTS, SensorRigConfig(backend="egl")).start()


@pytest.mark.slow  # a fresh worker process each: ~5 s
def test_forgotten_rig_leaves_no_process_or_shared_memory():
    script = (
        "from tests.test_sensors import OBJECTS; from teleop_studio.sensors import SensorRig;"
        "rig = SensorRig(OBJECTS).start(); print(rig.worker_pid, rig._shm.name, flush=True)"
    )
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    done = subprocess.run([sys.executable, "-c", script], cwd=root, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    pid, shm_name = done.stdout.split()[-2:]
    assert "leaked" not in done.stderr
    assert not os.path.exists(f"/dev/shm/{shm_name.lstrip('/')}")
    with pytest.raises(ProcessLookupError):
        os.kill(int(pid), 0)


def test_worker_shuts_down_cleanly():
    sensor_rig = SensorRig(OBJECTS).start()
    pid = sensor_rig.worker_pid
    assert pid is not None
    sensor_rig.close()
    sensor_rig.close()  # idempotent
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    with pytest.raises(RendererError, match="not running"):
        sensor_rig.publish(make_snapshot())


def test_dead_worker_raises_renderer_error():
    with SensorRig(OBJECTS) as sensor_rig:
        os.kill(sensor_rig.worker_pid, signal.SIGKILL)
        time.sleep(0.3)
        with pytest.raises(RendererError, match="died"):
            sensor_rig.render(make_snapshot())


@pytest.mark.slow
def test_bench_reports_live_rates_and_depth_fidelity():
    """The rate targets (30 Hz head, 25 Hz wrist) are checked by `teleop-studio bench sim`, not here: a
    timed assertion fails on a loaded machine. This test checks that every stream runs and the depth is right."""
    from teleop_studio.sensors import bench_sensors

    snapshots = [make_snapshot(np.full(7, 0.2 * np.sin(i / 30)), i / 240) for i in range(240)]
    result = bench_sensors(OBJECTS, snapshots, duration_s=3.0)
    assert result.head_camera_hz > 5 and result.wrist_camera_hz > 5
    assert result.all_sensors_head_hz > 5 and result.all_sensors_wrist_hz > 5
    assert result.depth_error_robot_mm < 5.0
