"""A small numeric IK on ``zgrasp.common.robot_model`` (damped least squares) for tests, benchmarks, demos.

The arm service has its own planner; this only places the simulated arm for hand-made scenes.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from zgrasp.common.robot_model import RobotModel


def pose_error(T: np.ndarray, T_goal: np.ndarray) -> np.ndarray:
    """6-vector: position error (m) and rotation vector (rad), both in the world frame."""
    dp = T_goal[:3, 3] - T[:3, 3]
    dr = Rotation.from_matrix(T_goal[:3, :3] @ T[:3, :3].T).as_rotvec()
    return np.concatenate([dp, dr])


def solve_ik(model: RobotModel, T_goal: np.ndarray, q0: np.ndarray, T_flange_frame: np.ndarray | None = None,
             tol_m: float = 1e-7, tol_rad: float = 1e-7, max_iter: int = 300, damping: float = 1e-4) -> np.ndarray | None:
    """Joint positions putting frame ``T_flange_frame`` (default: the TCP) at ``T_goal``, or None.

    Levenberg-Marquardt from ``q0`` (it finds the solution branch nearest the start).
    """
    T_ff = model.T_flange_tcp if T_flange_frame is None else np.asarray(T_flange_frame)
    lo, hi = np.asarray(model.joint_lower_rad), np.asarray(model.joint_upper_rad)
    q = np.asarray(q0, dtype=np.float64).copy()
    eps = 1e-7
    lam = damping
    e = pose_error(model.flange_pose(q) @ T_ff, T_goal)
    for _ in range(max_iter):
        if np.linalg.norm(e[:3]) < tol_m and np.linalg.norm(e[3:]) < tol_rad:
            return q
        T = model.flange_pose(q) @ T_ff
        J = np.empty((6, 6))
        for j in range(6):
            dq = q.copy()
            dq[j] += eps
            J[:, j] = pose_error(T, model.flange_pose(dq) @ T_ff) / eps
        while lam < 1e6:
            step = J.T @ np.linalg.solve(J @ J.T + lam * np.eye(6), e)
            n = np.linalg.norm(step)
            if n > 0.3:
                step *= 0.3 / n
            q_new = np.clip(q + step, lo, hi)
            e_new = pose_error(model.flange_pose(q_new) @ T_ff, T_goal)
            if np.linalg.norm(e_new) < np.linalg.norm(e):
                q, e, lam = q_new, e_new, max(lam / 3, 1e-9)
                break
            lam *= 10
        else:
            return None
    return q if (np.linalg.norm(e[:3]) < tol_m * 10 and np.linalg.norm(e[3:]) < tol_rad * 10) else None


def top_down_tcp(position: np.ndarray, closing_yaw_rad: float) -> np.ndarray:
    """A TCP pose approaching straight down (z = -world z) with the closing axis y at ``closing_yaw_rad``."""
    z = np.array([0.0, 0.0, -1.0])
    y = np.array([np.cos(closing_yaw_rad), np.sin(closing_yaw_rad), 0.0])
    x = np.cross(y, z)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = position
    return T
