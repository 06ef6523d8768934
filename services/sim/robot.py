"""The UR5 + gripper articulation: loaded from the generated URDF, with its joints, links and state."""

from __future__ import annotations

import numpy as np
import sapien

from zgrasp.common.gripper import GripperSpec
from zgrasp.common.robot_model import RobotModel
from zgrasp.services.sim.params import SimParams
from zgrasp.services.sim.poses import matrix_to_pose, pose_to_matrix
from zgrasp.services.sim.scene import G_ARM, G_OBJECT, G_TABLE
from zgrasp.services.sim.urdf import FINGER_JOINTS, FINGERS, write_urdf

ARM_NO_TABLE = ("base_link", "shoulder_link")  # they stand on the table


class SimRobot:
    """The articulation with its arm and finger joints; positions are read in the URDF's joint order."""

    def __init__(self, scene: sapien.Scene, p: SimParams, rm: RobotModel, g: GripperSpec, render: bool):
        self.urdf_path = write_urdf(rm, g, p, visuals=render)
        self.articulation = self._load(scene, p, rm)
        self.links = {link.get_name(): link for link in self.articulation.get_links()}
        self._set_collision_groups()
        self._set_pad_patches(p.pad_torsional_patch_radius_m)
        joints = {j.get_name(): j for j in self.articulation.get_active_joints()}
        self.arm_joints = [joints[n] for n in rm.joint_names]
        self.finger_joints = [joints[n] for n in FINGER_JOINTS]
        order = [j.get_name() for j in self.articulation.get_active_joints()]
        self.arm_idx = np.array([order.index(n) for n in rm.joint_names])
        self.finger_idx = np.array([order.index(n) for n in FINGER_JOINTS])
        for j in self.articulation.get_active_joints():
            j.set_friction(p.joint_friction)
        for j, k, d, f in zip(self.arm_joints, p.arm_stiffness_nm_rad, p.arm_damping_nms_rad, p.arm_force_limit_nm):
            j.set_drive_property(k, d, force_limit=f, mode="force")

    def _load(self, scene: sapien.Scene, p: SimParams, rm: RobotModel) -> sapien.physx.PhysxArticulation:
        loader = scene.create_urdf_loader()
        loader.fix_root_link = True
        loader.set_material(p.arm_link_friction, p.arm_link_friction, p.restitution)
        for finger in FINGERS:
            loader.set_link_material(finger, p.pad_friction, p.pad_friction, p.restitution)
        articulation = loader.load(str(self.urdf_path))
        articulation.set_root_pose(matrix_to_pose(rm.T_world_base))
        articulation.set_solver_position_iterations(p.solver_position_iterations)
        articulation.set_solver_velocity_iterations(p.solver_velocity_iterations)
        return articulation

    def _set_pad_patches(self, radius_m: float) -> None:
        """Torsional friction on the fingers' contacts over a patch of ``radius_m`` (0: PhysX's default, none)."""
        for finger in FINGERS:
            for shape in self.links[finger].get_collision_shapes():
                shape.set_patch_radius(radius_m)
                shape.set_min_patch_radius(radius_m)

    def _set_collision_groups(self) -> None:
        for name, link in self.links.items():
            mask = G_OBJECT if name in ARM_NO_TABLE else (G_OBJECT | G_TABLE)
            for shape in link.get_collision_shapes():
                shape.set_collision_groups([G_ARM, mask, 0, 0])

    def qpos(self) -> np.ndarray:
        return np.asarray(self.articulation.get_qpos(), dtype=np.float64)

    def qvel(self) -> np.ndarray:
        return np.asarray(self.articulation.get_qvel(), dtype=np.float64)

    def finger_ids(self) -> dict[int, int]:
        """Per-scene entity id of each finger link -> finger index (0 left, 1 right)."""
        return {self.links[f].entity.get_per_scene_id(): i for i, f in enumerate(FINGERS)}

    def link_pose(self, name: str) -> np.ndarray:
        return pose_to_matrix(self.links[name].entity.get_pose())

    def teleport(self, q: np.ndarray) -> None:
        """Set every joint position (URDF order) with zero velocity."""
        self.articulation.set_qpos(q.astype(np.float32))
        self.articulation.set_qvel(np.zeros_like(q, dtype=np.float32))

    def compensate_gravity(self) -> None:
        """Feed the passive forces (gravity, Coriolis and centrifugal) back as joint forces for the next step."""
        self.articulation.set_qf(self.articulation.compute_passive_force(gravity=True, coriolis_and_centrifugal=True))
