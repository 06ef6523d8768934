"""``sim``: the simulator's arm over its hardware keys ``sim/arm/state`` and ``sim/arm/execute``."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict

from zgrasp.common.messages import ExecutionResult, JointState, JointTrajectory, StateRequest
from zgrasp.common.transport import request
from zgrasp.services.arm.backends.base import ArmContext


class SimArmBackend:
    """``sim/arm/state`` (StateRequest -> JointState), ``sim/arm/execute`` (JointTrajectory ->
    ExecutionResult, replied when the trajectory has been played)."""

    class Config(BaseModel):
        model_config = ConfigDict(extra="forbid")

    def __init__(self, config: Config, context: ArmContext):
        self.session, self.keys = context.session, context.keys
        self.state_timeout_s = context.params.state_timeout_s
        self.execute_timeout_margin_s = context.params.execute_timeout_margin_s

    def joint_state(self) -> JointState:
        return request(self.session, self.keys.sim("arm/state"), StateRequest(), JointState, timeout_s=self.state_timeout_s)

    def execute(self, traj: JointTrajectory, timeout_s: float | None = None) -> ExecutionResult:
        if timeout_s is None:
            timeout_s = float(traj.times[-1]) + self.execute_timeout_margin_s
        return request(self.session, self.keys.sim("arm/execute"), traj, ExecutionResult, timeout_s=timeout_s)

    def close(self) -> None:
        pass
