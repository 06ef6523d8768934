"""The ``raycast`` depth renderer: the wrist camera's pixel rays cast on the CPU (Embree, open3d).

No render pipeline to build (SAPIEN's first picture through lavapipe costs seconds of LLVM work
per process), and depth is all the stack needs. Each frame reads the triangles SAPIEN would draw
-- every render body of the scene (table, legs, floor, arm links, hand, fingers, camera, object),
each render shape's own mesh parts scaled like SAPIEN scales them -- at the poses the entities
have now, and casts one ray per pixel with the camera's intrinsics from the near clip plane, so
geometry nearer than ``render_near_m`` vanishes as it does under SAPIEN's clip planes.

Rebuilding the ray-casting scene each frame is cheap (a few thousand triangles for the library);
the shapes' local meshes are read from SAPIEN once per entity and kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
import sapien

from zgrasp.common.geometry import invert_transform
from zgrasp.services.sim import depth as depthlib
from zgrasp.services.sim.errors import SimError
from zgrasp.services.sim.params import SimParams
from zgrasp.services.sim.poses import pose_to_matrix


@dataclass(frozen=True)
class LocalMesh:
    """One render shape of an entity: its mesh in the entity frame (m)."""

    vertices: np.ndarray  # (V, 3) float64
    triangles: np.ndarray  # (T, 3) int64


def pinhole_matrix(params: SimParams) -> o3d.core.Tensor:
    """The camera matrix for ``RaycastingScene.create_rays_pinhole``, whose pixel (u, v) ray passes
    through (u + 0.5, v + 0.5): the principal point moves half a pixel so integer indices stay pixel
    centres with ``depth.intrinsics`` (OpenCV), the pinhole SAPIEN's camera is given."""
    fx, fy, cx, cy = depthlib.intrinsics(params)
    return o3d.core.Tensor(np.array([[fx, 0.0, cx + 0.5], [0.0, fy, cy + 0.5], [0.0, 0.0, 1.0]]))


def world_rays(K: o3d.core.Tensor, T_world_sensor: np.ndarray, width_px: int, height_px: int,
               near_m: float) -> np.ndarray:
    """(H, W, 6) float32 world rays (origin, direction) of every pixel, each starting on the near
    clip plane; the directions have unit optical z, so a ray's parameter is depth beyond the plane."""
    extrinsic = o3d.core.Tensor(invert_transform(T_world_sensor))
    rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(K, extrinsic, width_px, height_px).numpy()
    rays[..., :3] += np.float32(near_m) * rays[..., 3:]
    return rays


def shape_scale(shape: sapien.render.RenderShape) -> np.ndarray:
    """How SAPIEN scales a shape's unit mesh parts: box half sizes, cylinder (half length, r, r)
    along its x axis, sphere radius, a triangle mesh's own scale."""
    if isinstance(shape, sapien.render.RenderShapeBox):
        return np.asarray(shape.half_size, dtype=np.float64)
    if isinstance(shape, sapien.render.RenderShapeCylinder):
        return np.array([shape.half_length, shape.radius, shape.radius], dtype=np.float64)
    if isinstance(shape, sapien.render.RenderShapeSphere):
        return np.full(3, shape.radius, dtype=np.float64)
    if isinstance(shape, sapien.render.RenderShapeTriangleMesh):
        return np.asarray(shape.scale, dtype=np.float64)
    raise SimError(f"the raycast depth renderer cannot draw a {type(shape).__name__}: use depth_renderer = \"sapien\"")


def entity_meshes(body: sapien.render.RenderBodyComponent) -> list[LocalMesh]:
    """Every visible shape of a render body as a mesh in its entity's frame."""
    meshes = []
    for shape in body.render_shapes:
        T = pose_to_matrix(shape.local_pose)
        scale = shape_scale(shape)
        for part in shape.parts:
            v = np.asarray(part.vertices, dtype=np.float64) * scale
            meshes.append(LocalMesh(v @ T[:3, :3].T + T[:3, 3], np.asarray(part.triangles, dtype=np.int64)))
    return meshes


def posed_triangles(bodies: list[tuple[np.ndarray, list[LocalMesh]]]) -> tuple[np.ndarray, np.ndarray]:
    """World vertices (float32) and triangle indices (uint32) of meshes given with their entity poses."""
    vertices, triangles, offset = [], [], 0
    for T, meshes in bodies:
        for m in meshes:
            vertices.append(m.vertices @ T[:3, :3].T + T[:3, 3])
            triangles.append(m.triangles + offset)
            offset += len(m.vertices)
    if not vertices:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
    return np.vstack(vertices).astype(np.float32), np.vstack(triangles).astype(np.uint32)


def cast_optical_depth(vertices: np.ndarray, triangles: np.ndarray, rays: np.ndarray, near_m: float,
                       far_m: float) -> np.ndarray:
    """Optical-frame z (float64, H x W) of the nearest triangle hit by :func:`world_rays`, NaN where
    none is hit before the far plane: the rays start on the near plane, so z = hit parameter + near."""
    scene = o3d.t.geometry.RaycastingScene()
    if len(triangles):
        scene.add_triangles(o3d.core.Tensor(vertices), o3d.core.Tensor(triangles))
    hit = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
    z = hit.astype(np.float64) + near_m
    z[~(z <= far_m)] = np.nan  # no hit is inf
    return z


class RaycastDepthRenderer:
    """Depth of ``scene`` seen from the optical frame of the camera's entity (the camera link), cast on the CPU."""

    def __init__(self, scene: sapien.Scene, camera: sapien.render.RenderCameraComponent, params: SimParams):
        self._scene, self._mount, self._params = scene, camera.entity, params
        self._K = pinhole_matrix(params)
        self._meshes: dict[tuple[int, str], list[LocalMesh]] = {}  # (per-scene id, name) -> the entity's shapes

    def _bodies(self) -> list[tuple[np.ndarray, list[LocalMesh]]]:
        bodies, seen = [], set()
        for entity in self._scene.entities:
            body = entity.find_component_by_type(sapien.render.RenderBodyComponent)
            if body is None or not body.is_enabled or body.visibility <= 0.0:
                continue
            key = (entity.get_per_scene_id(), entity.name)
            seen.add(key)
            if key not in self._meshes:
                self._meshes[key] = entity_meshes(body)
            bodies.append((pose_to_matrix(entity.get_pose()), self._meshes[key]))
        for key in set(self._meshes) - seen:  # removed entities (the previous object)
            del self._meshes[key]
        return bodies

    def depth_true(self) -> np.ndarray:
        """Noise-free optical-frame depth (float64, NaN where nothing is drawn), no range filter."""
        p = self._params
        vertices, triangles = posed_triangles(self._bodies())
        rays = world_rays(self._K, pose_to_matrix(self._mount.get_pose()), p.camera_width_px, p.camera_height_px,
                          p.render_near_m)
        return cast_optical_depth(vertices, triangles, rays, p.render_near_m, p.render_far_m)
