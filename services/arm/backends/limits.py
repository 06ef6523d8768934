"""The arm's own limits, checked on every trajectory before any backend runs it.

Joint velocities and accelerations (finite differences of the samples) within the robot's limits
times ``velocity_scale`` / ``acceleration_scale`` of ``config/arm.toml``; the TCP inside the
workspace box ``workspace_min_xyz_m`` .. ``workspace_max_xyz_m`` (world frame) and no faster
than ``max_tcp_speed_m_s``. A trajectory over any of them is refused, never clipped.
"""

from __future__ import annotations

import numpy as np

from zgrasp.common.messages import ExecutionResult, JointState, JointTrajectory
from zgrasp.common.robot_model import RobotModel
from zgrasp.services.arm.ik import ArmKinematics
from zgrasp.services.arm.params import ArmParams
from zgrasp.services.arm.trajectory import finite_differences, joint_limits

_ROUNDING = 1e-6  # relative slack for limits met exactly


def trajectory_violation(traj: JointTrajectory, model: RobotModel, params: ArmParams,
                         kin: ArmKinematics | None = None) -> str:
    """Why ``traj`` breaks the arm's workspace or speed caps (one line), or "" when it does not."""
    times, Q = np.asarray(traj.times, float), np.asarray(traj.positions, float)
    if len(times) < 2 or np.any(np.diff(times) <= 0):
        return "trajectory times must increase"
    vmax, amax = joint_limits(model, params)
    vel, acc = finite_differences(times, Q)
    for name, values, cap, unit in (("velocity", vel, vmax, "rad/s"), ("acceleration", acc, amax, "rad/s^2")):
        ratio = np.abs(values) / cap
        if ratio.max() > 1 + _ROUNDING:
            k, j = np.unravel_index(np.argmax(ratio), ratio.shape)
            return (f"joint {model.joint_names[j]} {name} {abs(values[k, j]):.3f} {unit} over the cap "
                    f"{cap[j]:.3f} {unit} at sample {k}")
    kin = kin or ArmKinematics(model, params)
    tcp = (kin.link_frames(Q)[:, -1] @ model.T_flange_tcp)[:, :3, 3]
    lo, hi = np.asarray(params.workspace_min_xyz_m), np.asarray(params.workspace_max_xyz_m)
    outside = np.flatnonzero(((tcp < lo) | (tcp > hi)).any(axis=1))
    if outside.size:
        k = outside[0]
        return f"TCP at {np.round(tcp[k], 3).tolist()} m leaves the workspace {lo.tolist()}..{hi.tolist()} at sample {k}"
    speed = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / np.diff(times)
    if speed.max() > params.max_tcp_speed_m_s * (1 + _ROUNDING):
        return f"TCP speed {speed.max():.3f} m/s over the cap {params.max_tcp_speed_m_s} m/s"
    return ""


class LimitedBackend:
    """Any arm backend behind :func:`trajectory_violation`: refused trajectories never reach it."""

    def __init__(self, inner, model: RobotModel, params: ArmParams):
        self.inner, self.model, self.params = inner, model, params
        self.kin = ArmKinematics(model, params)

    def joint_state(self) -> JointState:
        return self.inner.joint_state()

    def execute(self, traj: JointTrajectory, timeout_s: float | None = None) -> ExecutionResult:
        why = trajectory_violation(traj, self.model, self.params, self.kin)
        if why:
            start = np.asarray(traj.positions, float)[0]
            return ExecutionResult(final_positions=start, max_tracking_error_rad=0.0, ok=False,
                                   reason=f"refused by the arm's limits: {why}")
        return self.inner.execute(traj, timeout_s)

    def close(self) -> None:
        close = getattr(self.inner, "close", None)
        if callable(close):
            close()
