"""01 · One sensor frame: the Kinect v1 head cloud and both wrist cameras for the current world state.

Purpose: show the sensor rig on its own.
Demonstrates: ``SimWorld.sensor_snapshot``, ``SensorRig.render`` (a worker process with OpenGL on Mesa/EGL),
the cloud in the robot base frame.
"""

from __future__ import annotations

import argparse

import numpy as np

from teleop_studio import SensorRig, SensorRigConfig, SimWorld


def main(backend: str = "auto") -> None:
    with SimWorld("pick_and_place") as world, SensorRig(world.scene.objects, SensorRigConfig(backend=backend)) as rig:  # type: ignore[arg-type]
        frame = rig.render(world.sensor_snapshot())
        assert frame.head_cloud is not None
        points = frame.head_cloud.points_base_m
        print(f"renderer: {rig.backend}; head cloud: {len(points):,} points")
        print("cloud median (base frame, m):", np.round(np.median(points, axis=0), 3), "- the table top is z = -0.176")
        for side, image in frame.wrist_rgb.items():
            print(f"{side} wrist image {image.shape}, mean colour {np.round(image.reshape(-1, 3).mean(0), 1)}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", choices=["auto", "egl", "pybullet"], default="auto")
    main(parser.parse_args().backend)
