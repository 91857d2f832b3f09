"""Create pybullet bodies for our primitive scene objects."""

from __future__ import annotations

import numpy as np
from pybullet_utils.bullet_client import BulletClient

from teleop_studio.geometry import xyzw_from_wxyz
from teleop_studio.types import ObjectSpec


def _shape_kwargs(client: BulletClient, spec: ObjectSpec) -> dict:
    if spec.shape == "box":
        return {"shapeType": client.GEOM_BOX, "halfExtents": list(spec.size_m)}
    if spec.shape == "cylinder":
        radius, height = spec.size_m
        return {"shapeType": client.GEOM_CYLINDER, "radius": radius, "height": height}
    return {"shapeType": client.GEOM_SPHERE, "radius": spec.size_m[0]}


def create_object(client: BulletClient, spec: ObjectSpec) -> int:
    """Add one object; its base frame is the shape's centre (so pose == centre of mass)."""
    shape = _shape_kwargs(client, spec)
    visual = client.createVisualShape(
        **{("length" if k == "height" else k): v for k, v in shape.items()}, rgbaColor=list(spec.rgba)
    )
    collision = client.createCollisionShape(**shape) if spec.collides else -1
    body = client.createMultiBody(
        baseMass=spec.mass_kg,
        baseCollisionShapeIndex=collision,
        baseVisualShapeIndex=visual,
        basePosition=list(spec.position_m),
        baseOrientation=list(xyzw_from_wxyz(np.asarray(spec.quat_wxyz))),
    )
    if spec.collides:
        client.changeDynamics(
            body, -1, lateralFriction=spec.lateral_friction, rollingFriction=1e-4, spinningFriction=1e-3
        )
    return body
