"""The headless simulation demo: a scripted pick-and-place, scored, with sensor snapshots written to disk."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teleop_studio.bench.report import print_table, write_json
from teleop_studio.sim.scoring import PickPlaceScorer
from teleop_studio.sim.scripted_pick import pick_place_waypoints, run_waypoints
from teleop_studio.sim.world import SimWorld


@dataclass(frozen=True)
class DemoResult:
    success: bool
    elapsed_sim_s: float
    wall_s: float
    realtime_factor: float
    box_final_x_m: float
    box_final_y_m: float
    images_written: int


def run_demo(out_dir: Path, with_sensors: bool = True) -> DemoResult:
    out_dir.mkdir(parents=True, exist_ok=True)
    with SimWorld("pick_and_place") as world:
        scorer = PickPlaceScorer(world)
        start = time.perf_counter()
        for index in run_waypoints(world, pick_place_waypoints(world)):
            status = scorer.update()
            print(
                f"  waypoint {index}: t={status.elapsed_s:5.2f} s "
                f"lifted={status.lifted} held={status.held} in_zone={status.in_zone}"
            )
        wall = time.perf_counter() - start
        final = scorer.update()
        images = _write_sensor_images(world, out_dir) if with_sensors else 0
        box = world.object_pose("box")[0]
    return DemoResult(
        success=final.success,
        elapsed_sim_s=final.elapsed_s,
        wall_s=wall,
        realtime_factor=final.elapsed_s / wall,
        box_final_x_m=float(box[0]),
        box_final_y_m=float(box[1]),
        images_written=images,
    )


def _write_sensor_images(world: SimWorld, out_dir: Path) -> int:
    import cv2

    from teleop_studio.sensors import SensorRig

    with SensorRig(world.scene.objects) as rig:
        frame = rig.render(world.sensor_snapshot())
    written = 0
    for side, rgb in frame.wrist_rgb.items():
        cv2.imwrite(str(out_dir / f"wrist_{side}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        written += 1
    if frame.head_depth_m is not None:
        depth = frame.head_depth_m
        valid = depth > 0
        scaled = np.zeros(depth.shape, np.uint8)
        if valid.any():
            lo, hi = depth[valid].min(), depth[valid].max()
            scaled[valid] = (255 * (1 - (depth[valid] - lo) / max(hi - lo, 1e-6))).astype(np.uint8)
        cv2.imwrite(str(out_dir / "head_depth.png"), cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO))
        written += 1
    if frame.head_cloud is not None:
        np.savez_compressed(
            out_dir / "head_cloud.npz",
            points_base_m=frame.head_cloud.points_base_m,
            colors_rgb=frame.head_cloud.colors_rgb,
        )
    return written


def main_demo(out: Path, json_path: Path | None, sensors: bool) -> DemoResult:
    print("Teleop Studio headless demo: Baxter picks the box at A and places it in zone B (scripted, no operator)")
    result = run_demo(out, with_sensors=sensors)
    print_table("demo result", {k: v for k, v in result.__dict__.items()}, note=f"sensor images in {out}")
    write_json(json_path, result)
    return result
