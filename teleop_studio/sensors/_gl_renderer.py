"""Headless OpenGL (moderngl over EGL) rasterizer: colour plus metric depth for any camera.

All geometry lives in one vertex buffer tagged with a body index, and the body poses go up as one uniform
array, so a frame is one draw call: on llvmpipe the per-call overhead would otherwise rival the raster cost.
Depth is written as optical-frame z into a float target (clear value 0 = nothing hit), which avoids
linearizing the depth buffer and keeps full float precision at range.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from teleop_studio.errors import RendererError
from teleop_studio.sensors._backend import SensorRenderer
from teleop_studio.sensors._cameras import projection_from_intrinsics
from teleop_studio.sensors._meshes import RobotMeshes
from teleop_studio.sensors._scene import FLOOR_RGB, PosedScene, floor_mesh, primitive_mesh
from teleop_studio.types import CameraIntrinsics, ObjectSpec

_MAX_BODIES = 128

_VERTEX_SHADER = """
#version 330
uniform mat4 u_T_world_body[BODY_COUNT];
uniform mat4 u_T_camera_world;
uniform mat4 u_projection;
in vec3 in_position;
in vec3 in_normal;
in vec3 in_rgb;
in float in_body;
out vec3 v_normal_camera;
out vec3 v_rgb;
out float v_z;
void main() {
    mat4 T = u_T_camera_world * u_T_world_body[int(in_body)];
    vec4 p = T * vec4(in_position, 1.0);
    v_normal_camera = mat3(T) * in_normal;
    v_rgb = in_rgb;
    v_z = p.z;
    gl_Position = u_projection * p;
}
"""

_FRAGMENT_SHADER = """
#version 330
uniform vec3 u_light_camera;
in vec3 v_normal_camera;
in vec3 v_rgb;
in float v_z;
layout(location = 0) out vec4 out_rgb;
layout(location = 1) out float out_z;
void main() {
    vec3 n = normalize(v_normal_camera);
    // Two-sided Lambert: some DAE parts have flipped normals; a key light plus a headlight keeps both lit.
    float shade = 0.25 + 0.5 * abs(dot(n, u_light_camera)) + 0.25 * abs(n.z);
    out_rgb = vec4(v_rgb * shade, 1.0);
    out_z = v_z;
}
"""

_LIGHT_DIR_WORLD = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])


class GlRenderer(SensorRenderer):
    """Owns one EGL context; not thread-safe, use it from the thread that made it."""

    name = "egl"

    def __init__(
        self,
        meshes: RobotMeshes,
        link_order: Sequence[str],
        objects: Sequence[ObjectSpec],
        coarse_meshes: RobotMeshes | None = None,
    ):
        try:
            import moderngl

            # moderngl's stubs type ``backend`` wrongly (as a dict); the runtime takes the string.
            self._ctx = moderngl.create_standalone_context(backend="egl")  # type: ignore[arg-type]
        except Exception as exc:  # ImportError, or moderngl's generic Exception when libEGL is missing
            raise RendererError(
                f"cannot start a headless EGL OpenGL context ({exc}); install libegl1 libgl1-mesa-dri "
                "libegl-mesa0 (Debian/Ubuntu) or use backend='pybullet'"
            ) from exc
        self.body_count = len(link_order) + len(objects) + 1
        if self.body_count > _MAX_BODIES:
            raise RendererError(f"{self.body_count} bodies exceed the renderer's {_MAX_BODIES}; split the scene")
        self._program = self._ctx.program(
            vertex_shader=_VERTEX_SHADER.replace("BODY_COUNT", str(self.body_count)), fragment_shader=_FRAGMENT_SHADER
        )
        coarse_meshes = coarse_meshes or meshes
        vertices, indices = _pack_geometry((meshes, coarse_meshes), link_order, objects)
        self._vbo = self._ctx.buffer(vertices.tobytes())
        self._ibo = self._ctx.buffer(indices.tobytes())
        self._vao = self._ctx.vertex_array(
            self._program,
            [(self._vbo, "3f 3f 3f 1f", "in_position", "in_normal", "in_rgb", "in_body")],
            index_buffer=self._ibo,
            index_element_size=4,
        )
        self._targets: dict[tuple[int, int], object] = {}
        # Index ranges (first, count) of [fine robot][coarse robot][objects + floor] in the one index buffer.
        fine, coarse = (int(sum(len(f) for f in m.faces)) * 3 for m in (meshes, coarse_meshes))
        self._fine_range, self._coarse_range = (0, fine), (fine, coarse)
        self._scene_range = (fine + coarse, len(indices) - fine - coarse)
        self.triangle_count = len(indices) // 3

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
        # RGBA reads back ~10x faster than RGB on llvmpipe: a plain copy, no repacking.
        h, w = intrinsics.height_px, intrinsics.width_px
        assert rgba_out.shape == (h, w, 4) and rgba_out.dtype == np.uint8, (rgba_out.shape, rgba_out.dtype)
        assert depth_out.shape == (h, w) and depth_out.dtype == np.float32, (depth_out.shape, depth_out.dtype)
        T_world_bodies = scene.T_world_bodies
        assert T_world_bodies.shape == (self.body_count, 4, 4), T_world_bodies.shape
        fbo = self._target(w, h)
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        self._ctx.enable(self._ctx.DEPTH_TEST)
        T_camera_world = np.linalg.inv(T_world_optical)
        self._uniform("u_T_world_body").write(_column_major(T_world_bodies))
        self._uniform("u_T_camera_world").write(_column_major(T_camera_world))
        self._uniform("u_projection").write(_column_major(projection_from_intrinsics(intrinsics)))
        self._uniform("u_light_camera").value = tuple(T_camera_world[:3, :3] @ _LIGHT_DIR_WORLD)
        first, count = self._coarse_range if coarse else self._fine_range
        self._vao.render(first=first, vertices=count)
        if not robot_only:
            self._vao.render(first=self._scene_range[0], vertices=self._scene_range[1])
        fbo.read_into(rgba_out, components=4, attachment=0)
        fbo.read_into(depth_out, components=1, attachment=1, dtype="f4")

    def release(self) -> None:
        self._ctx.release()

    def _uniform(self, name: str):
        import moderngl

        member = self._program[name]
        assert isinstance(member, moderngl.Uniform), (name, type(member))
        return member

    def _target(self, w: int, h: int):
        if (w, h) not in self._targets:
            ctx = self._ctx
            colour, z = ctx.texture((w, h), 4), ctx.texture((w, h), 1, dtype="f4")
            self._targets[(w, h)] = ctx.framebuffer([colour, z], ctx.depth_renderbuffer((w, h)))
        return self._targets[(w, h)]


def _column_major(T: np.ndarray) -> bytes:
    # GLSL reads mat4 column by column; the transpose of a row-major C array is exactly that.
    return np.ascontiguousarray(np.swapaxes(T, -1, -2), dtype=np.float32).tobytes()


def _pack_geometry(
    robot_lods: tuple[RobotMeshes, ...], link_order: Sequence[str], objects: Sequence[ObjectSpec]
) -> tuple[np.ndarray, np.ndarray]:
    """Interleaved (V, 10) float32 vertices [pos, normal, rgb, body] and (F*3,) uint32 indices, robots first."""
    body_of_link = {name: i for i, name in enumerate(link_order)}
    parts: list[tuple[np.ndarray, np.ndarray, tuple, int]] = [
        (v, f, tuple(rgb), body_of_link[link])
        for meshes in robot_lods
        for link, v, f, rgb in zip(meshes.link_names, meshes.vertices_link_m, meshes.faces, meshes.rgb, strict=True)
    ]
    for i, spec in enumerate(objects):
        mesh = primitive_mesh(spec)
        parts.append((mesh.vertices, mesh.faces, spec.rgba[:3], len(link_order) + i))
    floor = floor_mesh()
    parts.append((floor.vertices, floor.faces, FLOOR_RGB, len(link_order) + len(objects)))
    blocks, index_blocks, offset = [], [], 0
    for vertices, faces, rgb, body in parts:
        normals = _vertex_normals(vertices, faces)
        block = np.empty((len(vertices), 10), dtype=np.float32)
        block[:, 0:3], block[:, 3:6], block[:, 6:9], block[:, 9] = vertices, normals, rgb, body
        blocks.append(block)
        index_blocks.append(np.asarray(faces, dtype=np.uint32).reshape(-1) + offset)
        offset += len(vertices)
    return np.concatenate(blocks), np.concatenate(index_blocks)


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    v = np.asarray(vertices, dtype=np.float64)
    tri = v[np.asarray(faces)]  # (F, 3, 3)
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # area-weighted
    normals = np.zeros_like(v)
    for k in range(3):
        np.add.at(normals, np.asarray(faces)[:, k], face_n)
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
