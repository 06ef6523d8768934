"""The SAPIEN world: table, UR5 + gripper + wrist depth camera, one object; lockstep physics.

``SimWorld`` is not thread-safe (nor is SAPIEN): one thread owns it (see ``service.py``). Physics
advances only inside a command -- :meth:`execute`, :meth:`drive_gripper`, :meth:`reset` (settle),
:meth:`verdict` (hold), :meth:`hold` -- at the fixed ``physics_hz`` step, so the sim is deterministic
and runs as fast as the CPU allows. ``sim_time_s`` counts simulated seconds since the world was made.

This module is the façade; the parts live beside it: ``scene`` (PhysX, table, floor, camera mount),
``robot`` (the articulation), ``gripper_drive`` (force-controlled fingers), ``arm`` (PD tracking),
``physics`` (the step and the clock), ``placement`` (the object actor), ``camera`` (pictures, noise).
"""

from __future__ import annotations

import logging
import time
from typing import Callable

import numpy as np
import sapien

from zgrasp.common.geometry import invert_transform
from zgrasp.common.gripper import GripperSpec, load_gripper_spec
from zgrasp.common.messages import (
    DepthFrame,
    ExecutionResult,
    GripperState,
    GroundTruth,
    JointState,
    SceneInfo,
    Verdict,
)
from zgrasp.common.messages.fields import as_pose
from zgrasp.common.robot_model import RobotModel, load_robot_model
from zgrasp.services.sim.arm import ArmController
from zgrasp.services.sim.camera import WristCamera
from zgrasp.services.sim.errors import BadGripperCommand, BadTrajectory, NoObject, SimError, UnknownObject  # noqa: F401
from zgrasp.services.sim.gripper_drive import GripperDrive
from zgrasp.services.sim.objects import ObjectSpec, get_object
from zgrasp.services.sim.params import SimParams, load_sim_params
from zgrasp.services.sim.physics import Physics
from zgrasp.services.sim.placement import check_object_pose, make_object, random_object_pose, settle
from zgrasp.services.sim.poses import matrix_to_pose as _matrix_to_pose  # noqa: F401  (tests import it from here)
from zgrasp.services.sim.poses import pose_floats
from zgrasp.services.sim.poses import pose_to_matrix as _pose_to_matrix
from zgrasp.services.sim.quaternions import Quat, Vec3, pose_drift, relative_pose
from zgrasp.services.sim.robot import SimRobot
from zgrasp.services.sim.scene import build_camera, build_table, make_scene
from zgrasp.services.sim.urdf import CAMERA, FLANGE, TCP
from zgrasp.services.sim.verdict import HoldRecord, judge

log = logging.getLogger("zgrasp.sim.world")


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
        self.observer: Callable[["SimWorld"], None] | None = None  # called every publish period in commands
        self._joint_seq = 0
        self._gripper_seq = 0
        self.object_entity: sapien.Entity | None = None
        self.object_spec: ObjectSpec | None = None
        self.object_rest_pose: np.ndarray | None = None
        self.scene = make_scene(self.params, render)
        self.table, self.floor = build_table(self.scene, self.params, render)
        self._build_robot()
        self.camera = build_camera(self.params, self.links[CAMERA].entity) if render else None
        self._camera = WristCamera(self.scene, self.camera, self.params)
        self.startup_s = time.perf_counter() - t0
        if render:
            log.info("rendering on %s", self.scene.render_system.device.name)

    def _build_robot(self) -> None:
        self._robot = SimRobot(self.scene, self.params, self.robot_model, self.gripper, self.render)
        self.robot, self.links, self.urdf_path = self._robot.articulation, self._robot.links, self._robot.urdf_path
        self.arm_joints, self.finger_joints = self._robot.arm_joints, self._robot.finger_joints
        self._fingers = GripperDrive(self._robot, self.params, self.gripper)
        self._physics = Physics(self.scene, self._robot, self._fingers, self.params, self._notify_observer)
        self._arm = ArmController(self._robot, self.robot_model, self.params, self._physics)
        self.set_arm_qpos(np.asarray(self.robot_model.home_joints_rad), gripper_width_m=self.gripper.max_opening_m)

    # --- clock --------------------------------------------------------------------------------------
    @property
    def sim_time_s(self) -> float:
        return self._physics.sim_time_s

    @property
    def steps(self) -> int:
        return self._physics.steps

    def _notify_observer(self) -> None:
        if self.observer is not None:
            self.observer(self)

    def hold(self, duration_s: float) -> None:
        """Advance physics with every drive target held."""
        self._physics.hold(duration_s)

    # --- state --------------------------------------------------------------------------------------
    def arm_qpos(self) -> np.ndarray:
        return self._arm.qpos()

    def arm_qvel(self) -> np.ndarray:
        return self._arm.qvel()

    def gripper_width(self) -> float:
        return self._fingers.width()

    def finger_positions_m(self) -> np.ndarray:
        """Each finger's travel from the TCP's centre plane (left, right; m): their sum is the width."""
        return self._fingers.positions()

    def link_pose(self, name: str) -> np.ndarray:
        return self._robot.link_pose(name)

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
        full = self._robot.qpos()
        full[self._robot.arm_idx] = q
        if gripper_width_m is not None:
            full[self._robot.finger_idx] = gripper_width_m / 2
            self._fingers.jump_to(gripper_width_m)
        self._robot.teleport(full)
        self._arm.hold_at(q.copy())
        self._fingers.apply_target()

    # --- scene reset --------------------------------------------------------------------------------
    def _remove_object(self) -> None:
        if self.object_entity is not None:
            self.scene.remove_entity(self.object_entity)
            self.object_entity = None
            self.object_spec = None
            self.object_rest_pose = None

    def random_object_pose(self, spec: ObjectSpec, seed: int) -> np.ndarray:
        """The seeded placement: x, y in the reach box, a yaw in the object's range, upright."""
        return random_object_pose(spec, seed, self.params)

    def reset(self, object_name: str, seed: int = 0, pose: np.ndarray | None = None) -> SceneInfo:
        """Object at a seeded (or given) pose, settled; arm at home, gripper open."""
        try:
            spec = get_object(object_name, self.params)
        except KeyError as e:
            raise UnknownObject(str(e.args[0])) from None
        T = (self.random_object_pose(spec, seed) if pose is None
             else check_object_pose(np.asarray(pose, dtype=np.float64), self.params))
        self._remove_object()
        self._fingers.set_force(self.gripper.max_force_n)
        self.set_arm_qpos(np.asarray(self.robot_model.home_joints_rad), gripper_width_m=self.gripper.max_opening_m)
        self.object_entity = make_object(self.scene, spec, T, self.params, self.render)
        self.object_spec = spec
        self._camera.start_scene(int(seed))
        t_settle = settle(self.object_entity, spec.name, self.params, self._physics.step)
        self.object_rest_pose = self.object_pose()
        return SceneInfo(object=spec.name, seed=int(seed), T_world_object=as_pose(self.object_rest_pose),
                         settle_s=t_settle, sim_time_s=self.sim_time_s)

    # --- depth camera -------------------------------------------------------------------------------
    def render_depth_true(self) -> np.ndarray:
        """Noise-free optical-frame depth (float64, NaN where nothing was drawn), no range filter."""
        return self._camera.render_depth_true()

    def capture(self) -> DepthFrame:
        """One sensor frame: rendered depth with the noise model, NaN outside the sensor range."""
        return self._camera.capture(stamp=self.sim_time_s)

    def render_color(self) -> np.ndarray:
        """RGB uint8 (H, W, 3) from the wrist camera (for logging and debugging)."""
        return self._camera.render_color()

    # --- arm ----------------------------------------------------------------------------------------
    def joint_state(self) -> JointState:
        self._joint_seq += 1
        return JointState(names=list(self.robot_model.joint_names), positions=self.arm_qpos(),
                          velocities=self.arm_qvel(), stamp=self.sim_time_s, seq=self._joint_seq)

    def validate_trajectory(self, times: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The trajectory with the current position prepended at t = 0; raises BadTrajectory with the reason."""
        return self._arm.validate(times, positions)

    def execute(self, times: np.ndarray, positions: np.ndarray) -> ExecutionResult:
        """Track the trajectory (linear interpolation at the physics rate as PD targets), then settle on its end."""
        return self._arm.execute(times, positions)

    def move_joints(self, q: np.ndarray, duration_s: float | None = None, rate_hz: float = 100.0) -> ExecutionResult:
        """Convenience (tests, benchmarks): a smooth (quintic) joint move from here to ``q``."""
        return self._arm.move_joints(q, duration_s, rate_hz)

    # --- gripper ------------------------------------------------------------------------------------
    def _finger_contacts(self) -> tuple[list[np.ndarray], list[float]]:
        """Contact points (world) of each finger with the object, and squeeze forces (N)."""
        return self._fingers.contacts(self.scene, self.object_entity, self.dt)

    def gripper_state(self) -> GripperState:
        width = self.gripper_width()
        _, force = self._finger_contacts()
        detected = self._fingers.object_detected(width)
        self._gripper_seq += 1
        return GripperState(width_m=max(width, 0.0), force_n=float(np.mean(force)), object_detected=detected,
                            stamp=self.sim_time_s, seq=self._gripper_seq)

    def drive_gripper(self, width_m: float, force_n: float, settle_s: float = 1.0) -> GripperState:
        """Drive the fingers toward ``width_m`` at most ``force_n`` each; return when they stop (or ``settle_s``)."""
        self._fingers.command(width_m, force_n)
        self._fingers.settle(settle_s, self.dt, self._physics.step)
        return self.gripper_state()

    # --- evaluation ---------------------------------------------------------------------------------
    def ground_truth(self) -> GroundTruth:
        return GroundTruth(object=self.object_spec.name if self.object_spec else "", T_world_object=as_pose(self.object_pose()),
                           T_world_tcp=as_pose(self.tcp_pose()), sim_time_s=self.sim_time_s)

    def _object_in_tcp(self, tcp: sapien.Entity) -> tuple[Vec3, Quat]:
        return relative_pose(pose_floats(tcp.get_pose()), pose_floats(self.object_entity.get_pose()))

    def _hold_measuring_drift(self, hold_s: float) -> tuple[float, float]:
        """Hold for ``hold_s`` (shaking the wrist if configured); the largest slip (m) and turn (rad) in the hand."""
        tcp = self.links[TCP].entity
        start = self._object_in_tcp(tcp)
        slip = rot = 0.0
        base = self._arm.target.copy()
        shake = self.params.verdict_shake_amplitude_rad > 0
        for k in range(int(round(hold_s / self.dt))):
            if shake:
                self._arm.shake_wrist(base, k)
            self._physics.step()
            d, a = pose_drift(start, self._object_in_tcp(tcp))
            slip, rot = max(slip, d), max(rot, a)
        self._arm.drive(base, np.zeros(6))
        return slip, rot

    def _finger_contacts_in_tcp(self) -> list[np.ndarray]:
        points, _ = self._finger_contacts()
        T_tcp_world = invert_transform(self.tcp_pose())
        return [pts @ T_tcp_world[:3, :3].T + T_tcp_world[:3, 3] if len(pts) else pts for pts in points]

    def verdict(self, hold_s: float = 2.0, min_lift_m: float = 0.10) -> Verdict:
        """Hold the current pose for ``hold_s`` (optionally shaking the wrist), then judge the grasp."""
        if self.object_entity is None or self.object_rest_pose is None:
            raise NoObject("no object in the scene: reset it with an object first")
        slip, rot = self._hold_measuring_drift(hold_s)
        local = self._finger_contacts_in_tcp()
        rec = HoldRecord(rest_z_m=float(self.object_rest_pose[2, 3]), z_m=float(self.object_pose()[2, 3]), slip_m=slip,
                         rotation_rad=rot, width_m=self.gripper_width(), contacts_left=local[0], contacts_right=local[1])
        return judge(rec, self.params, self.gripper, min_lift_m)
