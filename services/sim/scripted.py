"""Hand-placed grasps from ground truth (tests, benchmarks, library checks) -- never the planner's path.

The grasp comes from the object's ``grasp_hint`` and its true pose: a top-down TCP pose, then
pre-grasp above, descend, close, lift, hold and the physics verdict.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from zgrasp.common.messages import GripperState, Verdict
from zgrasp.services.sim.kinematics import solve_ik, top_down_tcp
from zgrasp.services.sim.world import SimWorld


class ScriptError(RuntimeError):
    pass


@dataclass
class GraspOutcome:
    verdict: Verdict
    grip: GripperState
    T_world_tcp: np.ndarray


def hint_tcp_pose(world: SimWorld) -> np.ndarray:
    """The object's hinted top-down grasp as a world TCP pose (closing yaw folded to suit the wrist)."""
    spec, T_obj = world.object_spec, world.object_pose()
    if spec is None:
        raise ScriptError("no object in the scene")
    hint = spec.grasp_hint
    p = T_obj @ np.array([0.0, 0.0, hint.tcp_z_m, 1.0])
    yaw_obj = Rotation.from_matrix(T_obj[:3, :3]).as_euler("zyx")[0]
    yaw = yaw_obj + hint.closing_yaw_rad
    R = world.tcp_pose()[:3, :3]
    home_yaw = np.arctan2(R[1, 1], R[0, 1])
    # a parallel gripper is symmetric: of yaw and yaw + pi, take the one nearer the wrist's current yaw
    if np.cos(yaw - home_yaw) < 0:
        yaw += np.pi
    return top_down_tcp(p[:3], yaw)


def move_tcp(world: SimWorld, T: np.ndarray, duration_s: float | None = None) -> None:
    q = solve_ik(world.robot_model, T, world.arm_qpos())
    if q is None:
        raise ScriptError(f"no IK solution for TCP at {np.round(T[:3, 3], 3).tolist()}")
    r = world.move_joints(q, duration_s)
    if not r.ok:
        raise ScriptError(f"move failed: {r.reason}")


def _blend(s: np.ndarray) -> np.ndarray:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def move_tcp_linear(world: SimWorld, T_goal: np.ndarray, steps: int = 10, speed_m_s: float = 0.1) -> None:
    """A straight-line TCP move: IK at ``steps`` points on the line, one smooth (quintic-timed) trajectory."""
    T0 = world.tcp_pose()
    q = world.arm_qpos()
    duration = max(float(np.linalg.norm(T_goal[:3, 3] - T0[:3, 3])) / speed_m_s, 0.2)
    ss = np.linspace(0.0, 1.0, steps + 1)
    qs = [q]
    for s in ss[1:]:
        T = T_goal.copy()
        T[:3, 3] = (1 - s) * T0[:3, 3] + s * T_goal[:3, 3]
        q = solve_ik(world.robot_model, T, q)
        if q is None:
            raise ScriptError(f"no IK solution along the line at {np.round(T[:3, 3], 3).tolist()}")
        qs.append(q)
    qs = np.array(qs)
    tt = np.linspace(0.0, duration, max(int(duration * 100), steps) + 1)
    bb = _blend(tt / duration)
    r = world.execute(tt, np.stack([np.interp(bb, ss, qs[:, j]) for j in range(qs.shape[1])], axis=1))
    if not r.ok:
        raise ScriptError(f"linear move failed: {r.reason}")


def scripted_grasp(world: SimWorld, lift_m: float = 0.15, hold_s: float = 2.0, pregrasp_m: float = 0.08,
                   force_n: float | None = None, T_grasp: np.ndarray | None = None) -> GraspOutcome:
    """Pre-grasp above, descend, close, lift ``lift_m``, hold and judge."""
    g = world.gripper
    T = hint_tcp_pose(world) if T_grasp is None else T_grasp
    above = T.copy()
    above[2, 3] += pregrasp_m
    world.drive_gripper(g.max_opening_m, g.max_force_n)
    move_tcp(world, above)
    move_tcp_linear(world, T)
    grip = world.drive_gripper(0.0, force_n or g.max_force_n)
    lifted = T.copy()
    lifted[2, 3] += lift_m
    move_tcp_linear(world, lifted)
    return GraspOutcome(verdict=world.verdict(hold_s=hold_s, min_lift_m=min(0.10, 0.6 * lift_m)), grip=grip, T_world_tcp=T)
