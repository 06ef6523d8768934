"""The SAPIEN world: table, UR5 + gripper + wrist depth camera, one object; lockstep physics.

``SimWorld`` is not thread-safe (nor is SAPIEN): one thread owns it (see ``service.py``). Physics
advances only inside a command -- :meth:`execute`, :meth:`drive_gripper`, :meth:`reset` (settle),
:meth:`verdict` (hold), :meth:`hold` -- at the fixed ``physics_hz`` step, so the sim is deterministic
and runs as fast as the CPU allows. ``sim_time_s`` counts simulated seconds since the world was made.
"""

from __future__ import annotations

import logging
import time
from typing import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from services.sim.render_env import prepare_environment

prepare_environment()

import sapien  # noqa: E402  (after the Mesa cache is configured)

from common.geometry import invert_transform  # noqa: E402
from common.gripper import GripperSpec, load_gripper_spec  # noqa: E402
from common.messages import (  # noqa: E402
    DepthFrame, ExecutionResult, GripperState, GroundTruth, JointState, SceneInfo, Verdict,
)
from common.messages.fields import as_pose  # noqa: E402
from common.robot_model import RobotModel, load_robot_model  # noqa: E402
from services.sim import depth as depthlib  # noqa: E402
from services.sim.objects import ObjectSpec, collision_hulls, get_object, hull_volume  # noqa: E402
from services.sim.params import SimParams, load_sim_params  # noqa: E402
from services.sim.urdf import CAMERA, FINGER_JOINTS, FINGERS, FLANGE, TCP, write_urdf  # noqa: E402
from services.sim.verdict import HoldRecord, judge, pose_drift  # noqa: E402

log = logging.getLogger("zgrasp.sim.world")

# Collision groups: shapes A, B collide iff (A.g0 & B.g1) or (A.g1 & B.g0).
G_ARM, G_TABLE, G_OBJECT = 1, 2, 4
ARM_NO_TABLE = ("base_link", "shoulder_link")  # they stand on the table
# Optical frame (z forward, x right, y down) -> SAPIEN camera entity (x forward, y left, z up).
R_OPTICAL_CAMERA = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


class SimError(ValueError):
    """A command the world refuses; ``code`` is the error reply's code."""

    code = "bad_request"


class UnknownObject(SimError):
    code = "unknown_object"


class BadTrajectory(SimError):
    code = "bad_trajectory"


class BadGripperCommand(SimError):
    code = "bad_gripper_command"


class NoObject(SimError):
    code = "no_object"


def _pose_to_matrix(pose: sapien.Pose) -> np.ndarray:
    T = np.eye(4)
    q = np.asarray(pose.q, dtype=np.float64)  # w, x, y, z
    T[:3, :3] = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    T[:3, 3] = np.asarray(pose.p, dtype=np.float64)
    return T


def _matrix_to_pose(T: np.ndarray) -> sapien.Pose:
    x, y, z, w = Rotation.from_matrix(np.asarray(T, dtype=np.float64)[:3, :3]).as_quat()
    return sapien.Pose(p=np.asarray(T[:3, 3], dtype=np.float32), q=np.array([w, x, y, z], dtype=np.float32))


class SimWorld:
    """One SAPIEN scene serving many episodes: reset swaps only the object actor."""

    def __init__(self, params: SimParams | None = None, robot: RobotModel | None = None,
                 gripper: GripperSpec | None = None, render: bool = True):
        t0 = time.perf_counter()
        self.params = params or load_sim_params()
        self.robot_model = robot or load_robot_model()
        self.gripper = gripper or load_gripper_spec()
        self.render = render
        self.dt = self.params.dt_s
        self.sim_time_s = 0.0
        self.steps = 0
        self.observer: Callable[["SimWorld"], None] | None = None  # called every publish period in commands
        self._publish_every = max(1, int(round(self.params.physics_hz / self.params.joint_state_publish_hz)))
        self._joint_seq = 0
        self._gripper_seq = 0
        self._frame_seq = 0  # frames since the world was made (DepthFrame.seq)
        self._frame_seq_scene = 0  # frames since the last reset (seeds the noise with the scene seed)
        self._scene_seed = 0
        self.object_entity: sapien.Entity | None = None
        self.object_spec: ObjectSpec | None = None
        self.object_rest_pose: np.ndarray | None = None
        self._configure_physx()
        systems = [sapien.physx.PhysxCpuSystem()]
        if render:
            sapien.render.set_camera_shader_dir(self.params.render_shader)
            systems.append(sapien.render.RenderSystem())
        self.scene = sapien.Scene(systems)
        self.scene.set_timestep(self.dt)
        if render:
            self.scene.render_system.ambient_light = [0.6, 0.6, 0.6]
        self._build_table()
        self._build_robot()
        self.camera = self._build_camera() if render else None
        self.startup_s = time.perf_counter() - t0
        if render:
            log.info("rendering on %s", self.scene.render_system.device.name)

    # --- construction ---------------------------------------------------------------------------
    def _configure_physx(self) -> None:
        p = self.params
        sapien.physx.set_scene_config(
            gravity=np.array([0.0, 0.0, -p.gravity_m_s2], dtype=np.float32), bounce_threshold=p.bounce_threshold_m_s,
            enable_pcm=True, enable_tgs=p.enable_tgs, enable_ccd=False, enable_enhanced_determinism=p.enhanced_determinism,
            enable_friction_every_iteration=True, cpu_workers=0)
        sapien.physx.set_body_config(solver_position_iterations=p.solver_position_iterations,
                                     solver_velocity_iterations=p.solver_velocity_iterations,
                                     sleep_threshold=p.sleep_threshold)
        sapien.physx.set_shape_config(contact_offset=p.contact_offset_m, rest_offset=p.rest_offset_m)
        sapien.physx.set_default_material(p.table_friction, p.table_friction, p.restitution)

    def _static_box(self, name: str, half: tuple[float, float, float], center: tuple[float, float, float],
                    collide: bool, color: tuple[float, float, float], friction: float) -> sapien.Entity:
        entity = sapien.Entity()
        entity.name = name
        body = sapien.physx.PhysxRigidStaticComponent()
        if collide:
            shape = sapien.physx.PhysxCollisionShapeBox(
                half_size=np.asarray(half, dtype=np.float32),
                material=sapien.physx.PhysxMaterial(friction, friction, self.params.restitution))
            shape.set_collision_groups([G_TABLE, G_OBJECT, 0, 0])
            body.attach(shape)
        entity.add_component(body)
        if self.render:
            rb = sapien.render.RenderBodyComponent()
            rb.attach(sapien.render.RenderShapeBox(np.asarray(half, dtype=np.float32),
                                                   sapien.render.RenderMaterial(base_color=[*color, 1.0])))
            entity.add_component(rb)
        entity.set_pose(sapien.Pose(p=np.asarray(center, dtype=np.float32)))
        self.scene.add_entity(entity)
        return entity

    def _build_table(self) -> None:
        p = self.params
        hx, hy, ht = p.table_size_x_m / 2, p.table_size_y_m / 2, p.table_thickness_m / 2
        self.table = self._static_box("table", (hx, hy, ht), (p.table_center_x_m, p.table_center_y_m, -ht), True,
                                      (0.55, 0.45, 0.35), p.table_friction)
        leg_h = (p.table_height_m - p.table_thickness_m) / 2
        leg = p.table_leg_size_m / 2
        for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
            self._static_box(f"table_leg_{i}", (leg, leg, leg_h),
                             (p.table_center_x_m + sx * (hx - leg), p.table_center_y_m + sy * (hy - leg),
                              -p.table_thickness_m - leg_h), False, (0.4, 0.3, 0.25), p.table_friction)
        half, thick = p.floor_half_size_m, p.table_thickness_m / 2
        self.floor = self._static_box("floor", (half, half, thick), (0.0, 0.0, -p.table_height_m - thick), True,
                                      (0.6, 0.6, 0.6), p.floor_friction)

    def _build_robot(self) -> None:
        p, g, rm = self.params, self.gripper, self.robot_model
        self.urdf_path = write_urdf(rm, g, p, visuals=self.render)
        loader = self.scene.create_urdf_loader()
        loader.fix_root_link = True
        loader.set_material(p.arm_link_friction, p.arm_link_friction, p.restitution)
        for finger in FINGERS:
            loader.set_link_material(finger, p.pad_friction, p.pad_friction, p.restitution)
        self.robot = loader.load(str(self.urdf_path))
        self.robot.set_root_pose(_matrix_to_pose(rm.T_world_base))
        self.robot.set_solver_position_iterations(p.solver_position_iterations)
        self.robot.set_solver_velocity_iterations(p.solver_velocity_iterations)
        self.links = {link.get_name(): link for link in self.robot.get_links()}
        for name, link in self.links.items():
            mask = G_OBJECT if name in ARM_NO_TABLE else (G_OBJECT | G_TABLE)
            for shape in link.get_collision_shapes():
                shape.set_collision_groups([G_ARM, mask, 0, 0])
        joints = {j.get_name(): j for j in self.robot.get_active_joints()}
        self.arm_joints = [joints[n] for n in rm.joint_names]
        self.finger_joints = [joints[n] for n in FINGER_JOINTS]
        order = [j.get_name() for j in self.robot.get_active_joints()]
        self._arm_idx = np.array([order.index(n) for n in rm.joint_names])
        self._finger_idx = np.array([order.index(n) for n in FINGER_JOINTS])
        for j in self.robot.get_active_joints():
            j.set_friction(p.joint_friction)
        for j, k, d, f in zip(self.arm_joints, p.arm_stiffness_nm_rad, p.arm_damping_nms_rad, p.arm_force_limit_nm):
            j.set_drive_property(k, d, force_limit=f, mode="force")
        self._finger_entities = {self.links[f].entity.get_per_scene_id(): i for i, f in enumerate(FINGERS)}
        self._grip_goal = g.max_opening_m
        self._grip_target = g.max_opening_m
        self._set_finger_drive(g.max_force_n)
        self.set_arm_qpos(np.asarray(rm.home_joints_rad), gripper_width_m=g.max_opening_m)

    def _build_camera(self) -> sapien.render.RenderCameraComponent:
        p = self.params
        fx, fy, _, _ = depthlib.intrinsics(p)
        cam = sapien.render.RenderCameraComponent(p.camera_width_px, p.camera_height_px)
        cam.set_perspective_parameters(p.render_near_m, p.render_far_m, fx, fy,
                                       p.camera_width_px / 2.0, p.camera_height_px / 2.0, 0.0)
        T = np.eye(4)
        T[:3, :3] = R_OPTICAL_CAMERA
        cam.set_local_pose(_matrix_to_pose(T))
        cam.name = "wrist_depth"
        self.links[CAMERA].entity.add_component(cam)
        return cam

    # --- state ------------------------------------------------------------------------------------
    def _qpos(self) -> np.ndarray:
        return np.asarray(self.robot.get_qpos(), dtype=np.float64)

    def arm_qpos(self) -> np.ndarray:
        return self._qpos()[self._arm_idx]

    def arm_qvel(self) -> np.ndarray:
        return np.asarray(self.robot.get_qvel(), dtype=np.float64)[self._arm_idx]

    def gripper_width(self) -> float:
        return float(np.sum(self._qpos()[self._finger_idx]))

    def link_pose(self, name: str) -> np.ndarray:
        return _pose_to_matrix(self.links[name].entity.get_pose())

    def flange_pose(self) -> np.ndarray:
        return self.link_pose(FLANGE)

    def tcp_pose(self) -> np.ndarray:
        return self.link_pose(TCP)

    def sensor_pose(self) -> np.ndarray:
        return self.link_pose(CAMERA)

    def object_pose(self) -> np.ndarray:
        if self.object_entity is None:
            raise NoObject("no object in the scene: reset it with an object first")
        return _pose_to_matrix(self.object_entity.get_pose())

    def set_arm_qpos(self, q: np.ndarray, gripper_width_m: float | None = None) -> None:
        """Teleport the arm (and optionally the fingers) with zero velocity; drive targets follow."""
        q = np.asarray(q, dtype=np.float64)
        full = self._qpos()
        full[self._arm_idx] = q
        if gripper_width_m is not None:
            full[self._finger_idx] = gripper_width_m / 2
            self._grip_goal = self._grip_target = gripper_width_m
        self.robot.set_qpos(full.astype(np.float32))
        self.robot.set_qvel(np.zeros_like(full, dtype=np.float32))
        self._set_arm_target(q, np.zeros(6))
        self._apply_finger_target()
        self._arm_target = q.copy()

    def _set_arm_target(self, q: np.ndarray, qd: np.ndarray) -> None:
        for j, qi, vi in zip(self.arm_joints, q, qd):
            j.set_drive_target(float(qi))
            j.set_drive_velocity_target(float(vi))

    def _set_finger_drive(self, force_n: float) -> None:
        p = self.params
        for j in self.finger_joints:
            j.set_drive_property(p.gripper_stiffness_n_m, p.gripper_damping_ns_m,
                                 force_limit=force_n * p.gripper_force_limit_factor, mode="force")
        self._grip_force = force_n
        self._grip_blocked = False

    def _apply_finger_target(self, width_rate_m_s: float = 0.0) -> None:
        for j in self.finger_joints:
            j.set_drive_target(float(self._grip_target / 2))
            j.set_drive_velocity_target(float(width_rate_m_s / 2))

    # --- stepping -----------------------------------------------------------------------------------
    def _finger_forces(self) -> np.ndarray:
        """Each finger's drive spring force toward the closed side (N): stiffness x (position - target)."""
        q = self._qpos()[self._finger_idx]
        return self.params.gripper_stiffness_n_m * (q - self._grip_target / 2)

    def _step(self) -> None:
        if self._grip_blocked:
            # force mode: a common target F/k inside the fingers' mean position, so each presses with F
            # and an off-centre object is pushed back to the middle (like the real linkage)
            q = self._qpos()[self._finger_idx]
            self._grip_target = max(2 * (float(np.mean(q)) - self._grip_force / self.params.gripper_stiffness_n_m),
                                    self._grip_goal)
            self._apply_finger_target()
        elif self._grip_target != self._grip_goal:
            # the common width target moves at the gripper speed; closing switches to force mode once both
            # fingers have stalled against something with the commanded force
            step = 2 * self.params.gripper_speed_m_s * self.dt
            delta = self._grip_goal - self._grip_target
            v = np.asarray(self.robot.get_qvel(), dtype=np.float64)[self._finger_idx]
            stalled = np.max(np.abs(v)) < self.params.gripper_stall_velocity_m_s
            if delta < 0 and stalled and np.min(self._finger_forces()) >= self._grip_force:
                self._grip_blocked = True
            else:
                self._grip_target = self._grip_goal if abs(delta) <= step else self._grip_target + np.sign(delta) * step
                moving = self._grip_target != self._grip_goal
                self._apply_finger_target(np.sign(delta) * self.params.gripper_speed_m_s if moving else 0.0)
        self.robot.set_qf(self.robot.compute_passive_force(gravity=True, coriolis_and_centrifugal=True))
        self.scene.step()
        self.steps += 1
        self.sim_time_s += self.dt
        if self.observer is not None and self.steps % self._publish_every == 0:
            self.observer(self)

    def hold(self, duration_s: float) -> None:
        """Advance physics with every drive target held."""
        for _ in range(int(round(duration_s / self.dt))):
            self._step()

    # --- scene reset ----------------------------------------------------------------------------------
    def _remove_object(self) -> None:
        if self.object_entity is not None:
            self.scene.remove_entity(self.object_entity)
            self.object_entity = None
            self.object_spec = None
            self.object_rest_pose = None

    def _make_object(self, spec: ObjectSpec, pose: np.ndarray) -> sapien.Entity:
        p = self.params
        hulls = collision_hulls(spec, p)
        density = spec.mass_kg / sum(hull_volume(h) for h in hulls)
        material = sapien.physx.PhysxMaterial(spec.friction, spec.friction, p.restitution)
        body = sapien.physx.PhysxRigidDynamicComponent()
        for h in hulls:
            shape = sapien.physx.PhysxCollisionShapeConvexMesh(np.asarray(h, dtype=np.float32), np.ones(3, dtype=np.float32), material)
            shape.set_density(density)
            shape.set_collision_groups([G_OBJECT, G_ARM | G_TABLE | G_OBJECT, 0, 0])
            body.attach(shape)
        body.set_linear_damping(p.object_linear_damping)
        body.set_angular_damping(p.object_angular_damping)
        entity = sapien.Entity()
        entity.name = f"object:{spec.name}"
        if self.render:
            mesh = spec.visual_mesh()
            rb = sapien.render.RenderBodyComponent()
            rb.attach(sapien.render.RenderShapeTriangleMesh(
                np.asarray(mesh.vertices, dtype=np.float32), np.asarray(mesh.faces, dtype=np.uint32),
                np.asarray(mesh.vertex_normals, dtype=np.float32), np.zeros((len(mesh.vertices), 2), dtype=np.float32),
                sapien.render.RenderMaterial(base_color=[*spec.color, 1.0])))
            entity.add_component(rb)
        entity.add_component(body)
        entity.set_pose(_matrix_to_pose(pose))
        self.scene.add_entity(entity)
        return entity

    def random_object_pose(self, spec: ObjectSpec, seed: int) -> np.ndarray:
        """The seeded placement: x, y in the reach box, a yaw in the object's range, upright."""
        p = self.params
        rng = np.random.default_rng(abs(int(seed)))
        x = rng.uniform(*p.object_x_range_m)
        y = rng.uniform(*p.object_y_range_m)
        yaw = rng.uniform(*spec.yaw_range_rad)
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("z", yaw).as_matrix()
        T[:3, 3] = (x, y, p.object_drop_height_m)
        return T

    def reset(self, object_name: str, seed: int = 0, pose: np.ndarray | None = None) -> SceneInfo:
        """Object at a seeded (or given) pose, settled; arm at home, gripper open."""
        try:
            spec = get_object(object_name)
        except KeyError as e:
            raise UnknownObject(str(e.args[0])) from None
        T = self.random_object_pose(spec, seed) if pose is None else self._check_pose(np.asarray(pose, dtype=np.float64))
        self._remove_object()
        g = self.gripper
        self._set_finger_drive(g.max_force_n)
        self.set_arm_qpos(np.asarray(self.robot_model.home_joints_rad), gripper_width_m=g.max_opening_m)
        self.object_entity = self._make_object(spec, T)
        self.object_spec = spec
        self._scene_seed = int(seed)
        self._frame_seq_scene = 0
        t_settle = self._settle()
        self.object_rest_pose = self.object_pose()
        return SceneInfo(object=spec.name, seed=int(seed), T_world_object=as_pose(self.object_rest_pose),
                         settle_s=t_settle, sim_time_s=self.sim_time_s)

    def _check_pose(self, T: np.ndarray) -> np.ndarray:
        p = self.params
        x, y, z = T[:3, 3]
        on_table = (abs(x - p.table_center_x_m) <= p.table_size_x_m / 2 and abs(y - p.table_center_y_m) <= p.table_size_y_m / 2)
        if not (T.shape == (4, 4) and np.all(np.isfinite(T)) and on_table and -0.005 <= z <= 1.0):
            raise SimError(f"object pose at ({x:.3f}, {y:.3f}, {z:.3f}) m is not over the table top (z >= 0)")
        return T

    def _settle(self) -> float:
        p = self.params
        body = self.object_entity.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
        n_min, n_max = int(round(p.settle_min_s / self.dt)), int(round(p.settle_max_s / self.dt))
        for i in range(1, n_max + 1):
            self._step()
            if i >= n_min and (np.linalg.norm(body.get_linear_velocity()) < p.settle_linear_velocity_m_s
                               and np.linalg.norm(body.get_angular_velocity()) < p.settle_angular_velocity_rad_s):
                return i * self.dt
        log.warning("object %s still moving after the %.1f s settle", self.object_spec.name, p.settle_max_s)
        return n_max * self.dt

    # --- depth camera -------------------------------------------------------------------------------------
    def render_depth_true(self) -> np.ndarray:
        """Noise-free optical-frame depth (float64, NaN where nothing was drawn), no range filter."""
        if self.camera is None:
            raise SimError("this world was made without rendering")
        self.scene.update_render()
        self.camera.take_picture()
        buf = self.camera.get_picture("GbufferDepth")
        return depthlib.linearize(buf, self.params.render_near_m, self.params.render_far_m)

    def capture(self) -> DepthFrame:
        """One sensor frame: rendered depth with the noise model, NaN outside the sensor range."""
        z = self.render_depth_true()
        rng = np.random.default_rng([self.params.depth_seed % (1 << 63), abs(self._scene_seed), self._frame_seq_scene])
        depth = depthlib.apply_noise(z, self.params, rng)
        fx, fy, cx, cy = depthlib.intrinsics(self.params)
        frame = DepthFrame(depth=depth, fx=fx, fy=fy, cx=cx, cy=cy, stamp=self.sim_time_s, seq=self._frame_seq)
        self._frame_seq += 1
        self._frame_seq_scene += 1
        return frame

    def render_color(self) -> np.ndarray:
        """RGB uint8 (H, W, 3) from the wrist camera (for logging and debugging)."""
        if self.camera is None:
            raise SimError("this world was made without rendering")
        self.scene.update_render()
        self.camera.take_picture()
        rgba = self.camera.get_picture("Color")
        return (np.clip(rgba[..., :3], 0, 1) * 255).astype(np.uint8)

    # --- arm ------------------------------------------------------------------------------------------------
    def joint_state(self) -> JointState:
        self._joint_seq += 1
        return JointState(names=list(self.robot_model.joint_names), positions=self.arm_qpos(),
                          velocities=self.arm_qvel(), stamp=self.sim_time_s, seq=self._joint_seq)

    def validate_trajectory(self, times: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The trajectory with the current position prepended at t = 0; raises BadTrajectory with the reason."""
        p, rm = self.params, self.robot_model
        times = np.asarray(times, dtype=np.float64)
        positions = np.asarray(positions, dtype=np.float64)
        n = len(rm.joint_names)
        if times.ndim != 1 or len(times) == 0:
            raise BadTrajectory("times must be a non-empty 1-D array")
        if positions.ndim != 2 or positions.shape[1] != n:
            raise BadTrajectory(f"positions must be (N, {n}) for the {n} arm joints, got shape {positions.shape}")
        if positions.shape[0] != len(times):
            raise BadTrajectory(f"{len(times)} times but {positions.shape[0]} waypoints")
        if len(times) > p.trajectory_max_waypoints:
            raise BadTrajectory(f"{len(times)} waypoints, over the cap of {p.trajectory_max_waypoints}")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions))):
            raise BadTrajectory("trajectory has NaN or infinite values")
        if times[0] < 0:
            raise BadTrajectory(f"times must start at >= 0 s, got {times[0]}")
        if np.any(np.diff(times) <= 0):
            i = int(np.argmax(np.diff(times) <= 0))
            raise BadTrajectory(f"times must increase strictly: t[{i}] = {times[i]} then t[{i + 1}] = {times[i + 1]}")
        if times[-1] > p.trajectory_max_duration_s:
            raise BadTrajectory(f"trajectory lasts {times[-1]:.1f} s, over the cap of {p.trajectory_max_duration_s:.1f} s")
        lo = np.asarray(rm.joint_lower_rad) - p.trajectory_limit_margin_rad
        hi = np.asarray(rm.joint_upper_rad) + p.trajectory_limit_margin_rad
        bad = (positions < lo) | (positions > hi)
        if np.any(bad):
            i, j = map(int, np.argwhere(bad)[0])
            raise BadTrajectory(f"waypoint {i}: {rm.joint_names[j]} = {positions[i, j]:.4f} rad is outside its limits "
                                f"[{rm.joint_lower_rad[j]}, {rm.joint_upper_rad[j]}]")
        q0 = self.arm_qpos()
        if times[0] < 0.5 * self.dt:
            err = np.abs(positions[0] - q0)
            if np.max(err) > p.trajectory_start_tolerance_rad:
                j = int(np.argmax(err))
                raise BadTrajectory(f"trajectory starts at t=0 with {rm.joint_names[j]} = {positions[0, j]:.4f} rad but the "
                                    f"arm is at {q0[j]:.4f} rad (tolerance {p.trajectory_start_tolerance_rad} rad)")
            times, positions = times.copy(), positions.copy()
            times[0] = 0.0
            positions[0] = q0
        else:
            times = np.concatenate([[0.0], times])
            positions = np.vstack([q0, positions])
        if len(times) > 1:
            vel = np.abs(np.diff(positions, axis=0)) / np.diff(times)[:, None]
            vmax = np.asarray(rm.joint_max_velocity_rad_s) * p.trajectory_velocity_margin
            over = vel > vmax
            if np.any(over):
                i, j = map(int, np.argwhere(over)[0])
                raise BadTrajectory(f"segment {i}: {rm.joint_names[j]} would move at {vel[i, j]:.2f} rad/s, over its "
                                    f"limit of {rm.joint_max_velocity_rad_s[j]} rad/s")
        return times, positions

    def execute(self, times: np.ndarray, positions: np.ndarray) -> ExecutionResult:
        """Track the trajectory (linear interpolation at the physics rate as PD targets), then settle on its end."""
        p = self.params
        times, positions = self.validate_trajectory(times, positions)
        t_start = self.sim_time_s
        n_steps = int(np.ceil(times[-1] / self.dt - 1e-9))
        ts = np.arange(1, n_steps + 1) * self.dt
        targets = np.stack([np.interp(ts, times, positions[:, j]) for j in range(positions.shape[1])], axis=1)
        seg = np.clip(np.searchsorted(times, ts, side="left") - 1, 0, len(times) - 2) if len(times) > 1 else None
        slopes = (np.diff(positions, axis=0) / np.diff(times)[:, None]) if len(times) > 1 else None
        max_err = 0.0
        for k in range(n_steps):
            qd = slopes[seg[k]] if slopes is not None else np.zeros(6)
            self._set_arm_target(targets[k], qd)
            self._arm_target = targets[k]
            self._step()
            err = np.abs(self.arm_qpos() - targets[k])
            max_err = max(max_err, float(err.max()))
            if err.max() > p.execute_abort_error_rad:
                return self._protective_stop(err, t_start, max_err)
        goal = positions[-1]
        self._set_arm_target(goal, np.zeros(6))
        self._arm_target = goal
        for _ in range(int(round(p.execute_settle_s / self.dt))):
            err = np.abs(self.arm_qpos() - goal)
            if err.max() <= p.execute_goal_tolerance_rad and np.abs(self.arm_qvel()).max() < p.execute_settle_velocity_rad_s:
                break
            self._step()
        err = np.abs(self.arm_qpos() - goal)
        ok = bool(err.max() <= p.execute_goal_tolerance_rad)
        reason = "" if ok else (f"{self.robot_model.joint_names[int(err.argmax())]} stopped {err.max():.4f} rad from the goal "
                                f"(tolerance {p.execute_goal_tolerance_rad} rad): blocked?")
        return ExecutionResult(final_positions=self.arm_qpos(), max_tracking_error_rad=max_err, ok=ok, reason=reason,
                               duration_s=self.sim_time_s - t_start)

    def _protective_stop(self, err: np.ndarray, t_start: float, max_err: float) -> ExecutionResult:
        q = self.arm_qpos()
        self._set_arm_target(q, np.zeros(6))
        self._arm_target = q
        self.hold(0.1)
        j = int(err.argmax())
        return ExecutionResult(
            final_positions=self.arm_qpos(), max_tracking_error_rad=max_err, ok=False,
            reason=(f"protective stop: {self.robot_model.joint_names[j]} tracking error {err[j]:.3f} rad over "
                    f"{self.params.execute_abort_error_rad} rad (collision?)"),
            duration_s=self.sim_time_s - t_start)

    def move_joints(self, q: np.ndarray, duration_s: float | None = None, rate_hz: float = 100.0) -> ExecutionResult:
        """Convenience (tests, benchmarks): a smooth (quintic) joint move from here to ``q``."""
        q0, q = self.arm_qpos(), np.asarray(q, dtype=np.float64)
        vmax = np.asarray(self.robot_model.joint_max_velocity_rad_s) * 0.5
        if duration_s is None:
            duration_s = max(0.2, float(np.max(1.875 * np.abs(q - q0) / vmax)))  # quintic peak speed 1.875 x mean
        n = max(2, int(np.ceil(duration_s * rate_hz)) + 1)
        s = np.linspace(0.0, 1.0, n)
        blend = 10 * s**3 - 15 * s**4 + 6 * s**5
        return self.execute(s * duration_s, q0 + blend[:, None] * (q - q0))

    # --- gripper ------------------------------------------------------------------------------------------
    def _finger_contacts(self) -> tuple[list[np.ndarray], list[float]]:
        """Contact points (world) of each finger with anything but the other finger, and squeeze forces (N)."""
        points: list[list[np.ndarray]] = [[], []]
        force = [0.0, 0.0]
        obj_id = self.object_entity.get_per_scene_id() if self.object_entity is not None else None
        for c in self.scene.physx_system.get_contacts():
            ids = [b.entity.get_per_scene_id() for b in c.bodies]
            for k in (0, 1):
                f = self._finger_entities.get(ids[k])
                if f is None or ids[1 - k] in self._finger_entities:
                    continue
                for pt in c.points:
                    force[f] += abs(float(np.dot(pt.impulse, pt.normal))) / self.dt
                    if ids[1 - k] == obj_id:
                        points[f].append(np.asarray(pt.position, dtype=np.float64))
        return [np.array(p).reshape(-1, 3) for p in points], force

    def gripper_state(self) -> GripperState:
        width = self.gripper_width()
        _, force = self._finger_contacts()
        p = self.params
        stopped_short = self._grip_blocked or (self._grip_target == self._grip_goal
                                               and width - self._grip_goal > p.gripper_detect_margin_m)
        detected = bool(stopped_short and width > p.gripper_min_object_width_m)
        self._gripper_seq += 1
        return GripperState(width_m=max(width, 0.0), force_n=float(np.mean(force)), object_detected=detected,
                            stamp=self.sim_time_s, seq=self._gripper_seq)

    def drive_gripper(self, width_m: float, force_n: float, settle_s: float = 1.0) -> GripperState:
        """Drive the fingers toward ``width_m`` at most ``force_n`` each; return when they stop (or ``settle_s``)."""
        g, p = self.gripper, self.params
        if not (0.0 <= width_m <= g.max_opening_m + 1e-9):
            raise BadGripperCommand(f"width {width_m:.4f} m outside the gripper's range [0, {g.max_opening_m}] m")
        if not (0.0 < force_n <= g.max_force_n + 1e-9):
            raise BadGripperCommand(f"force {force_n:.1f} N outside (0, {g.max_force_n}] N")
        self._set_finger_drive(force_n)
        self._grip_goal = float(width_m)
        max_steps = int(round(min(settle_s, p.gripper_max_settle_s) / self.dt))
        min_still = max(1, int(round(p.gripper_settle_min_s / self.dt)))
        still = 0
        for _ in range(max_steps):
            self._step()
            v = np.abs(np.asarray(self.robot.get_qvel(), dtype=np.float64)[self._finger_idx]).max()
            done = self._grip_blocked or self._grip_target == self._grip_goal
            still = still + 1 if (done and v < p.gripper_settle_velocity_m_s) else 0
            if still >= min_still:
                break
        return self.gripper_state()

    # --- evaluation ---------------------------------------------------------------------------------------
    def ground_truth(self) -> GroundTruth:
        return GroundTruth(object=self.object_spec.name if self.object_spec else "", T_world_object=as_pose(self.object_pose()),
                           T_world_tcp=as_pose(self.tcp_pose()), sim_time_s=self.sim_time_s)

    def verdict(self, hold_s: float = 2.0, min_lift_m: float = 0.10) -> Verdict:
        """Hold the current pose for ``hold_s`` (optionally shaking the wrist), then judge the grasp."""
        p = self.params
        if self.object_entity is None or self.object_rest_pose is None:
            raise NoObject("no object in the scene: reset it with an object first")
        T0 = invert_transform(self.tcp_pose()) @ self.object_pose()
        slip = rot = 0.0
        base = self._arm_target.copy()
        n = int(round(hold_s / self.dt))
        for k in range(n):
            if p.verdict_shake_amplitude_rad > 0:
                w = 2 * np.pi * p.verdict_shake_hz
                off = p.verdict_shake_amplitude_rad * np.sin(w * k * self.dt)
                q, qd = base.copy(), np.zeros(6)
                q[[3, 5]] += off
                qd[[3, 5]] = p.verdict_shake_amplitude_rad * w * np.cos(w * k * self.dt)
                self._set_arm_target(q, qd)
            self._step()
            d, a = pose_drift(T0, invert_transform(self.tcp_pose()) @ self.object_pose())
            slip, rot = max(slip, d), max(rot, a)
        self._set_arm_target(base, np.zeros(6))
        points, _ = self._finger_contacts()
        T_tcp_world = invert_transform(self.tcp_pose())
        local = [pts @ T_tcp_world[:3, :3].T + T_tcp_world[:3, 3] if len(pts) else pts for pts in points]
        rec = HoldRecord(rest_z_m=float(self.object_rest_pose[2, 3]), z_m=float(self.object_pose()[2, 3]), slip_m=slip,
                         rotation_rad=rot, width_m=self.gripper_width(), contacts_left=local[0], contacts_right=local[1])
        return judge(rec, p, self.gripper, min_lift_m)
