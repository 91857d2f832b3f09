"""Baxter's visual meshes, simplified once and cached on disk, ready for a rasterizer or a ray caster.

The URDF's COLLADA meshes hold ~340k triangles per robot; llvmpipe cannot draw that at 30 Hz on two cores,
so every part is merged (the DAE files repeat vertices per face) and decimated with fast-simplification.
Decimation takes seconds, so the result is cached in an ``.npz`` keyed by the URDF's text and the ratio;
``ratio=1.0`` gives the merged full-resolution meshes, which the fidelity check ray-casts as ground truth.
"""

from __future__ import annotations

import hashlib
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from teleop_studio.errors import RendererError
from teleop_studio.geometry import rpy_to_matrix
from teleop_studio.robot.description import cache_dir, load_baxter

# Head depth must stay within 5 mm (mean) of the full meshes: 0.15 measured 1.4-2.5 mm over four arm poses,
# 0.1 up to 4.2 mm (too close) and 0.2 up to 1.7 mm at ~20 % more raster time.
DEFAULT_MESH_RATIO = 0.15
# Wrist views are RGB only, so they draw a much coarser robot: vertex work is llvmpipe's serial part.
DEFAULT_COARSE_MESH_RATIO = 0.05
_CACHE_VERSION = 1
_FALLBACK_RGB = (0.55, 0.55, 0.55)
_MIN_FACES_TO_SIMPLIFY = 300  # tiny parts (screws, labels) lose their shape entirely when decimated
# Sensor housings sit around the camera origins; drawn, they would fill the view of the camera inside them.
_SKIPPED_LINK_SUFFIXES = ("_camera_link", "_range_link", "_accelerometer_link")
_SKIPPED_LINK_PREFIXES = ("collision_head_link",)


@dataclass(frozen=True)
class RobotMeshes:
    """All visual parts of the robot, each in its link's frame; one part per (visual, material)."""

    link_names: tuple[str, ...]  # (P,) link of each part
    vertices_link_m: tuple[np.ndarray, ...]  # (P,) of (V_i, 3) float32
    faces: tuple[np.ndarray, ...]  # (P,) of (F_i, 3) uint32
    rgb: np.ndarray  # (P, 3) float32 in [0, 1]
    ratio: float

    @property
    def face_count(self) -> int:
        return int(sum(len(f) for f in self.faces))


def load_robot_meshes(ratio: float = DEFAULT_MESH_RATIO, urdf_path: Path | None = None) -> RobotMeshes:
    """Simplified visual meshes of Baxter (from the disk cache when present); ``ratio`` = kept face fraction."""
    if not 0.0 < ratio <= 1.0:
        raise RendererError(f"mesh ratio must be in (0, 1], got {ratio}; 0.2 keeps depth error near 2.5 mm")
    urdf = Path(urdf_path or load_baxter().urdf_path)
    text = urdf.read_text()
    key = hashlib.sha1(f"{text}|{ratio:.4f}|v{_CACHE_VERSION}".encode()).hexdigest()[:16]
    cache = _mesh_cache_dir() / f"baxter_meshes_{key}.npz"
    if cache.is_file():
        try:
            return _read_cache(cache, ratio)
        except (OSError, KeyError, ValueError):
            pass  # a corrupt or foreign file: rebuild and overwrite it
    meshes = _build(text, ratio)
    _write_cache(cache, meshes)
    return meshes


def _mesh_cache_dir() -> Path:
    return cache_dir()


def _build(urdf_text: str, ratio: float) -> RobotMeshes:
    links, verts, faces, colours = [], [], [], []
    for link, T_link_visual, parts in _iter_visual_parts(ET.fromstring(urdf_text)):
        for mesh, rgb in parts:
            v, f = _merged_and_simplified(mesh, ratio)
            v = v @ T_link_visual[:3, :3].T + T_link_visual[:3, 3]  # (V, 3) in the link frame
            links.append(link)
            verts.append(v.astype(np.float32))
            faces.append(f.astype(np.uint32))
            colours.append(rgb)
    if not links:
        raise RendererError("the URDF has no visual geometry to render; check that it is Baxter's URDF")
    return RobotMeshes(tuple(links), tuple(verts), tuple(faces), np.asarray(colours, dtype=np.float32), ratio)


def _iter_visual_parts(root: ET.Element):
    """Yield (link, T_link_visual, [(trimesh, rgb)]) for every <visual> we draw."""
    materials = {m.get("name"): _rgba_of(m) for m in root.findall("material")}
    for link in root.findall("link"):
        name = link.get("name", "")
        if name.endswith(_SKIPPED_LINK_SUFFIXES) or name.startswith(_SKIPPED_LINK_PREFIXES):
            continue
        for visual in link.findall("visual"):
            urdf_rgb = _visual_rgb(visual, materials)
            geometry = visual.find("geometry")
            if geometry is None or len(geometry) == 0:
                continue
            parts = _geometry_parts(geometry[0], urdf_rgb)
            if parts:
                yield name, _origin_matrix(visual.find("origin")), parts


def _geometry_parts(shape: ET.Element, urdf_rgb: tuple[float, ...] | None) -> list[tuple[trimesh.Trimesh, tuple]]:
    fallback = urdf_rgb or _FALLBACK_RGB
    if shape.tag == "mesh":
        path = shape.get("filename", "")
        if not os.path.isfile(path):
            raise RendererError(f"visual mesh {path!r} is missing; reinstall example-robot-data")
        scale = np.array([float(s) for s in shape.get("scale", "1 1 1").split()])
        parts: list[tuple[trimesh.Trimesh, tuple]] = []
        scene = trimesh.load(path, force="scene")
        assert isinstance(scene, trimesh.Scene), type(scene)
        for geom in scene.dump():
            if not isinstance(geom, trimesh.Trimesh):
                continue  # COLLADA files may carry lines or points; only triangles are drawn
            geom.apply_scale(scale)
            parts.append((geom, _dae_rgb(geom) or fallback))
        return parts
    if shape.tag == "box":
        mesh = trimesh.creation.box(extents=[float(s) for s in shape.get("size", "0 0 0").split()])
    elif shape.tag == "cylinder":
        mesh = trimesh.creation.cylinder(radius=float(shape.get("radius", 0)), height=float(shape.get("length", 0)))
    elif shape.tag == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=float(shape.get("radius", 0)))
    else:
        return []
    return [(mesh, fallback)]


def _dae_rgb(mesh: trimesh.Trimesh) -> tuple[float, float, float] | None:
    # Only an explicit COLLADA material counts; trimesh's default ColorVisuals grey would hide the URDF colour.
    material = getattr(mesh.visual, "material", None)
    colour = getattr(material, "baseColorFactor", None)
    if colour is None:
        return None
    rgb = np.asarray(colour, dtype=np.float64)[:3]
    return tuple(rgb / 255.0 if rgb.max() > 1.0 else rgb)


def _visual_rgb(visual: ET.Element, materials: dict) -> tuple[float, ...] | None:
    material = visual.find("material")
    if material is None:
        return None
    return _rgba_of(material) or materials.get(material.get("name"))


def _rgba_of(material: ET.Element) -> tuple[float, ...] | None:
    colour = material.find("color")
    if colour is None or colour.get("rgba") is None:
        return None
    return tuple(float(c) for c in colour.get("rgba", "").split()[:3])


def _origin_matrix(origin: ET.Element | None) -> np.ndarray:
    T = np.eye(4)
    if origin is not None:
        T[:3, :3] = rpy_to_matrix(np.array([float(v) for v in origin.get("rpy", "0 0 0").split()]))
        T[:3, 3] = [float(v) for v in origin.get("xyz", "0 0 0").split()]
    return T


def _merged_and_simplified(mesh: trimesh.Trimesh, ratio: float) -> tuple[np.ndarray, np.ndarray]:
    import fast_simplification  # imported late: only the cache builder needs it

    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)  # DAE exports repeat each vertex per face
    mesh.update_faces(mesh.nondegenerate_faces())
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    if ratio < 1.0 and len(faces) >= _MIN_FACES_TO_SIMPLIFY:
        vertices, faces = fast_simplification.simplify(vertices, faces, target_reduction=1.0 - ratio)
    return vertices, faces


def _write_cache(path: Path, meshes: RobotMeshes) -> None:
    tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")
    np.savez(
        tmp,
        link_names=np.array(meshes.link_names),
        vertex_counts=np.array([len(v) for v in meshes.vertices_link_m]),
        face_counts=np.array([len(f) for f in meshes.faces]),
        vertices=np.concatenate(meshes.vertices_link_m),
        faces=np.concatenate(meshes.faces),
        rgb=meshes.rgb,
    )
    tmp.replace(path)  # atomic: a concurrent reader sees the old file or the whole new one


def _read_cache(path: Path, ratio: float) -> RobotMeshes:
    with np.load(path) as data:
        v_split = np.cumsum(data["vertex_counts"])[:-1]
        f_split = np.cumsum(data["face_counts"])[:-1]
        return RobotMeshes(
            link_names=tuple(str(n) for n in data["link_names"]),
            vertices_link_m=tuple(np.split(data["vertices"].astype(np.float32), v_split)),
            faces=tuple(np.split(data["faces"].astype(np.uint32), f_split)),
            rgb=data["rgb"].astype(np.float32),
            ratio=ratio,
        )
