"""The UR5 as mounted (``config/robot.toml``): forward kinematics and the flange mounts.

Used by the sim (to build its URDF), the camera (T_world_sensor from joint states) and the arm
(IK, trajectories). Metres and radians; world z up.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.spatial.transform import Rotation

from zgrasp.common.config import CONFIG_DIR, load_toml
from zgrasp.common.geometry import make_transform

ROBOT_TOML = CONFIG_DIR / "robot.toml"
N_JOINTS = 6
Vec6 = list[float]
Vec3 = list[float]


class RobotModel(BaseModel):
    """Kinematic description of the arm, its base placement and its flange mounts."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = "ur5"
    joint_names: list[str] = Field(min_length=N_JOINTS, max_length=N_JOINTS)
    dh_d_m: Vec6
    dh_a_m: Vec6
    dh_alpha_rad: Vec6
    joint_lower_rad: Vec6
    joint_upper_rad: Vec6
    joint_max_velocity_rad_s: Vec6
    joint_max_acceleration_rad_s2: Vec6
    base_xyz_m: Vec3
    base_rpy_rad: Vec3
    home_joints_rad: Vec6
    flange_to_tcp_xyz_m: Vec3
    flange_to_tcp_rpy_rad: Vec3
    flange_to_sensor_xyz_m: Vec3
    flange_to_sensor_rpy_rad: Vec3

    @property
    def T_world_base(self) -> np.ndarray:
        return _xyz_rpy(self.base_xyz_m, self.base_rpy_rad)

    @property
    def T_flange_tcp(self) -> np.ndarray:
        return _xyz_rpy(self.flange_to_tcp_xyz_m, self.flange_to_tcp_rpy_rad)

    @property
    def T_flange_sensor(self) -> np.ndarray:
        return _xyz_rpy(self.flange_to_sensor_xyz_m, self.flange_to_sensor_rpy_rad)

    def link_transforms(self, q: np.ndarray) -> list[np.ndarray]:
        """World poses of the DH frames 0..6 (frame 6 is the flange) for joint positions ``q``."""
        q = np.asarray(q, dtype=float)
        T = self.T_world_base.copy()
        frames = [T.copy()]
        for i in range(N_JOINTS):
            T = T @ dh_transform(q[i], self.dh_d_m[i], self.dh_a_m[i], self.dh_alpha_rad[i])
            frames.append(T.copy())
        return frames

    def flange_pose(self, q: np.ndarray) -> np.ndarray:
        """T_world_flange for joint positions ``q`` (rad)."""
        return self.link_transforms(q)[-1]

    def tcp_pose(self, q: np.ndarray) -> np.ndarray:
        """T_world_tcp for joint positions ``q`` (rad)."""
        return self.flange_pose(q) @ self.T_flange_tcp

    def sensor_pose(self, q: np.ndarray) -> np.ndarray:
        """T_world_sensor (optical frame) for joint positions ``q`` (rad)."""
        return self.flange_pose(q) @ self.T_flange_sensor


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH link transform Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([
        [ct, -st * ca, st * sa, a * ct],
        [st, ct * ca, -ct * sa, a * st],
        [0.0, sa, ca, d],
        [0.0, 0.0, 0.0, 1.0],
    ])


def _xyz_rpy(xyz: Vec3, rpy: Vec3) -> np.ndarray:
    return make_transform(Rotation.from_euler("xyz", rpy).as_matrix(), np.asarray(xyz))


def load_robot_model(path: str | Path | None = None) -> RobotModel:
    """Read the robot description TOML (default: the repository's ``config/robot.toml``)."""
    return RobotModel(**load_toml(Path(path) if path else ROBOT_TOML))
