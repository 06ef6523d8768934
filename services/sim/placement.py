"""The object actor: building it from its spec, where a reset puts it, and letting it settle."""

from __future__ import annotations

import logging
from typing import Callable

import numpy as np
import sapien

from zgrasp.services.sim.errors import SimError
from zgrasp.services.sim.objects import ObjectSpec, collision_hulls, hull_volume, seeded_object_pose
from zgrasp.services.sim.params import SimParams
from zgrasp.services.sim.poses import matrix_to_pose
from zgrasp.services.sim.scene import G_ARM, G_OBJECT, G_TABLE

log = logging.getLogger("zgrasp.sim.world")

POSE_MIN_Z_M = -0.005  # a given pose may sit a hair below the table top
POSE_MAX_Z_M = 1.0


def make_object(scene: sapien.Scene, spec: ObjectSpec, pose: np.ndarray, p: SimParams, render: bool) -> sapien.Entity:
    """A dynamic actor of convex hulls with the spec's mass and friction, added to ``scene`` at ``pose``."""
    body = _object_body(spec, p)
    entity = sapien.Entity()
    entity.name = f"object:{spec.name}"
    if render:
        entity.add_component(_object_visual(spec))
    entity.add_component(body)
    entity.set_pose(matrix_to_pose(pose))
    scene.add_entity(entity)
    return entity


def _object_body(spec: ObjectSpec, p: SimParams) -> sapien.physx.PhysxRigidDynamicComponent:
    hulls = collision_hulls(spec, p)
    density = spec.mass_kg / sum(hull_volume(h) for h in hulls)
    material = sapien.physx.PhysxMaterial(spec.friction, spec.friction, p.restitution)
    body = sapien.physx.PhysxRigidDynamicComponent()
    for h in hulls:
        shape = sapien.physx.PhysxCollisionShapeConvexMesh(np.asarray(h, dtype=np.float32), np.ones(3, dtype=np.float32),
                                                           material)
        shape.set_density(density)
        shape.set_collision_groups([G_OBJECT, G_ARM | G_TABLE | G_OBJECT, 0, 0])
        body.attach(shape)
    body.set_linear_damping(p.object_linear_damping)
    body.set_angular_damping(p.object_angular_damping)
    return body


def _object_visual(spec: ObjectSpec) -> sapien.render.RenderBodyComponent:
    mesh = spec.visual_mesh()
    rb = sapien.render.RenderBodyComponent()
    rb.attach(sapien.render.RenderShapeTriangleMesh(
        np.asarray(mesh.vertices, dtype=np.float32), np.asarray(mesh.faces, dtype=np.uint32),
        np.asarray(mesh.vertex_normals, dtype=np.float32), np.zeros((len(mesh.vertices), 2), dtype=np.float32),
        sapien.render.RenderMaterial(base_color=[*spec.color, 1.0])))
    return rb


def random_object_pose(spec: ObjectSpec, seed: int, p: SimParams) -> np.ndarray:
    """The seeded placement (``objects.seeded_object_pose``: sapien-free, shared with the offline evaluator)."""
    return seeded_object_pose(spec, seed, p)


def check_object_pose(T: np.ndarray, p: SimParams) -> np.ndarray:
    """``T`` if it is a finite pose over the table top; raises SimError otherwise."""
    x, y, z = T[:3, 3]
    on_table = (abs(x - p.table_center_x_m) <= p.table_size_x_m / 2 and abs(y - p.table_center_y_m) <= p.table_size_y_m / 2)
    if not (T.shape == (4, 4) and np.all(np.isfinite(T)) and on_table and POSE_MIN_Z_M <= z <= POSE_MAX_Z_M):
        raise SimError(f"object pose at ({x:.3f}, {y:.3f}, {z:.3f}) m is not over the table top (z >= 0)")
    return T


def settle(entity: sapien.Entity, name: str, p: SimParams, step: Callable[[], None]) -> float:
    """Step until the object has been still for ``settle_still_s`` (at least ``settle_min_s`` in all, at
    most ``settle_max_s``); the time it took. One still step is not enough: a rocking or rolling
    object is still for an instant at each turn, then rolls on under the camera."""
    body = entity.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
    body.set_linear_damping(p.settle_linear_damping)
    body.set_angular_damping(p.settle_angular_damping)
    try:
        return _steps_until_still(body, name, p, step)
    finally:
        body.set_linear_damping(p.object_linear_damping)
        body.set_angular_damping(p.object_angular_damping)


def _steps_until_still(body: sapien.physx.PhysxRigidDynamicComponent, name: str, p: SimParams,
                       step: Callable[[], None]) -> float:
    n_min, n_max = int(round(p.settle_min_s / p.dt_s)), int(round(p.settle_max_s / p.dt_s))
    n_still, still = max(1, int(round(p.settle_still_s / p.dt_s))), 0
    for i in range(1, n_max + 1):
        step()
        moving = (np.linalg.norm(body.get_linear_velocity()) >= p.settle_linear_velocity_m_s
                  or np.linalg.norm(body.get_angular_velocity()) >= p.settle_angular_velocity_rad_s)
        still = 0 if moving else still + 1
        if i >= n_min and still >= n_still:
            return i * p.dt_s
    log.warning("object %s still moving after the %.1f s settle", name, p.settle_max_s)
    return n_max * p.dt_s
