"""``virtual``: an arm that checks and never moves — every trajectory the service would send is
"executed" by reporting its end as reached, so IK, collision checks, timing and the caps all run
while no hardware (and no simulator) receives anything. For dry runs and cells without an arm."""

from __future__ import annotations

import time

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from zgrasp.common.messages import ExecutionResult, JointState, JointTrajectory
from zgrasp.services.arm.backends.base import ArmContext


class VirtualArmConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    start_joints_rad: list[float] | None = Field(None, min_length=6, max_length=6,
                                                 description="where the virtual arm starts (None: the robot's home)")


class VirtualArm:
    Config = VirtualArmConfig

    def __init__(self, config: VirtualArmConfig, context: ArmContext):
        self.names = list(context.model.joint_names)
        self.q = np.asarray(config.start_joints_rad or context.model.home_joints_rad, float)
        self.trajectories = 0  # how many it was given (none of them reached any hardware)

    def joint_state(self) -> JointState:
        return JointState(names=self.names, positions=self.q.copy(), velocities=np.zeros_like(self.q), stamp=time.time())

    def execute(self, traj: JointTrajectory, timeout_s: float | None = None) -> ExecutionResult:
        self.trajectories += 1
        self.q = np.asarray(traj.positions, float)[-1].copy()
        return ExecutionResult(final_positions=self.q.copy(), max_tracking_error_rad=0.0, ok=True,
                               reason="virtual arm: checked, not executed", duration_s=float(traj.times[-1]))

    def close(self) -> None:
        pass
