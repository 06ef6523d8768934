"""The static scene: PhysX settings, the SAPIEN scene itself, the table and floor, the wrist camera."""

from __future__ import annotations

import numpy as np
import sapien

from zgrasp.services.sim import depth as depthlib
from zgrasp.services.sim.params import SimParams
from zgrasp.services.sim.poses import matrix_to_pose
from zgrasp.services.sim.render_env import prepare_environment

# Collision groups: shapes A, B collide iff (A.g0 & B.g1) or (A.g1 & B.g0).
G_ARM, G_TABLE, G_OBJECT = 1, 2, 4
# Optical frame (z forward, x right, y down) -> SAPIEN camera entity (x forward, y left, z up).
R_OPTICAL_CAMERA = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
AMBIENT_LIGHT = [0.6, 0.6, 0.6]
TABLE_TOP_COLOR = (0.55, 0.45, 0.35)
TABLE_LEG_COLOR = (0.4, 0.3, 0.25)
FLOOR_COLOR = (0.6, 0.6, 0.6)
CAMERA_NAME = "wrist_depth"


def configure_physx(p: SimParams) -> None:
    """Process-wide PhysX defaults; they apply to everything made afterwards."""
    sapien.physx.set_scene_config(
        gravity=np.array([0.0, 0.0, -p.gravity_m_s2], dtype=np.float32), bounce_threshold=p.bounce_threshold_m_s,
        enable_pcm=True, enable_tgs=p.enable_tgs, enable_ccd=False, enable_enhanced_determinism=p.enhanced_determinism,
        enable_friction_every_iteration=True, cpu_workers=0)
    sapien.physx.set_body_config(solver_position_iterations=p.solver_position_iterations,
                                 solver_velocity_iterations=p.solver_velocity_iterations,
                                 sleep_threshold=p.sleep_threshold)
    sapien.physx.set_shape_config(contact_offset=p.contact_offset_m, rest_offset=p.rest_offset_m)
    sapien.physx.set_default_material(p.table_friction, p.table_friction, p.restitution)


def make_scene(p: SimParams, render: bool) -> sapien.Scene:
    """A CPU PhysX scene at the physics step, with a render system when ``render``."""
    configure_physx(p)
    systems = [sapien.physx.PhysxCpuSystem()]
    if render:
        prepare_environment()  # before the first render system: Mesa reads its cache location then
        sapien.render.set_camera_shader_dir(p.render_shader)
        systems.append(sapien.render.RenderSystem())
    scene = sapien.Scene(systems)
    scene.set_timestep(p.dt_s)
    if render:
        scene.render_system.ambient_light = AMBIENT_LIGHT
    return scene


def _static_box(scene: sapien.Scene, p: SimParams, render: bool, name: str, half: tuple[float, float, float],
                center: tuple[float, float, float], collide: bool, color: tuple[float, float, float],
                friction: float) -> sapien.Entity:
    entity = sapien.Entity()
    entity.name = name
    body = sapien.physx.PhysxRigidStaticComponent()
    if collide:
        shape = sapien.physx.PhysxCollisionShapeBox(
            half_size=np.asarray(half, dtype=np.float32),
            material=sapien.physx.PhysxMaterial(friction, friction, p.restitution))
        shape.set_collision_groups([G_TABLE, G_OBJECT, 0, 0])
        body.attach(shape)
    entity.add_component(body)
    if render:
        rb = sapien.render.RenderBodyComponent()
        rb.attach(sapien.render.RenderShapeBox(np.asarray(half, dtype=np.float32),
                                               sapien.render.RenderMaterial(base_color=[*color, 1.0])))
        entity.add_component(rb)
    entity.set_pose(sapien.Pose(p=np.asarray(center, dtype=np.float32)))
    scene.add_entity(entity)
    return entity


def build_table(scene: sapien.Scene, p: SimParams, render: bool) -> tuple[sapien.Entity, sapien.Entity]:
    """The table (top at z = 0, legs for looks only) and the floor below it; returns (table, floor)."""
    hx, hy, ht = p.table_size_x_m / 2, p.table_size_y_m / 2, p.table_thickness_m / 2
    table = _static_box(scene, p, render, "table", (hx, hy, ht), (p.table_center_x_m, p.table_center_y_m, -ht), True,
                        TABLE_TOP_COLOR, p.table_friction)
    leg_h = (p.table_height_m - p.table_thickness_m) / 2
    leg = p.table_leg_size_m / 2
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        _static_box(scene, p, render, f"table_leg_{i}", (leg, leg, leg_h),
                    (p.table_center_x_m + sx * (hx - leg), p.table_center_y_m + sy * (hy - leg),
                     -p.table_thickness_m - leg_h), False, TABLE_LEG_COLOR, p.table_friction)
    half, thick = p.floor_half_size_m, p.table_thickness_m / 2
    floor = _static_box(scene, p, render, "floor", (half, half, thick), (0.0, 0.0, -p.table_height_m - thick), True,
                        FLOOR_COLOR, p.floor_friction)
    return table, floor


def build_camera(p: SimParams, mount: sapien.Entity) -> sapien.render.RenderCameraComponent:
    """The wrist depth camera's pinhole, attached to ``mount`` with its optical axis along the link's z."""
    fx, fy, _, _ = depthlib.intrinsics(p)
    cam = sapien.render.RenderCameraComponent(p.camera_width_px, p.camera_height_px)
    cam.set_perspective_parameters(p.render_near_m, p.render_far_m, fx, fy,
                                   p.camera_width_px / 2.0, p.camera_height_px / 2.0, 0.0)
    T = np.eye(4)
    T[:3, :3] = R_OPTICAL_CAMERA
    cam.set_local_pose(matrix_to_pose(T))
    cam.name = CAMERA_NAME
    mount.add_component(cam)
    return cam
