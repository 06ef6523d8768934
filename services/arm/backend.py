"""What the arm service drives: a backend that reports joints and executes joint trajectories.

:class:`SimArmBackend` talks to the sim's hardware-level keys over Zenoh. A real-robot backend
(e.g. UR RTDE) would implement the same two calls.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
import zenoh

from common.keys import Keys
from common.messages import ExecutionResult, JointState, JointTrajectory, StateRequest
from common.robot_model import RobotModel
from common.transport import request


@runtime_checkable
class ArmBackend(Protocol):
    """The arm hardware as the service sees it. Both calls raise ``RemoteError`` when the
    hardware does not answer (code ``no_reply``) or refuses."""

    def joint_state(self) -> JointState:
        """Current joint positions and velocities."""
        ...

    def execute(self, traj: JointTrajectory, timeout_s: float | None = None) -> ExecutionResult:
        """Run ``traj`` to its end (blocking) and say how it went."""
        ...


class SimArmBackend:
    """The sim's arm: ``sim/arm/state`` (StateRequest -> JointState) and ``sim/arm/execute``
    (JointTrajectory -> ExecutionResult, replied when the trajectory has been played)."""

    def __init__(self, session: zenoh.Session, keys: Keys, state_timeout_s: float = 2.0,
                 execute_timeout_margin_s: float = 5.0):
        self.session = session
        self.keys = keys
        self.state_timeout_s = state_timeout_s
        self.execute_timeout_margin_s = execute_timeout_margin_s

    def joint_state(self) -> JointState:
        return request(self.session, self.keys.sim("arm/state"), StateRequest(), JointState, timeout_s=self.state_timeout_s)

    def execute(self, traj: JointTrajectory, timeout_s: float | None = None) -> ExecutionResult:
        if timeout_s is None:
            timeout_s = float(traj.times[-1]) + self.execute_timeout_margin_s
        return request(self.session, self.keys.sim("arm/execute"), traj, ExecutionResult, timeout_s=timeout_s)


def positions_in_model_order(state: JointState, model: RobotModel) -> np.ndarray:
    """The state's positions reordered to ``model.joint_names``; ValueError when a joint is missing."""
    q = np.asarray(state.positions, float)
    if list(state.names) == list(model.joint_names) or not state.names:
        if q.shape != (len(model.joint_names),):
            raise ValueError(f"joint state has {q.shape[0]} positions, the robot has {len(model.joint_names)} joints")
        return q
    index = {n: i for i, n in enumerate(state.names)}
    missing = [n for n in model.joint_names if n not in index]
    if missing or len(state.names) != len(q):
        raise ValueError(f"joint state lacks {missing or 'consistent positions'} (names {state.names})")
    return np.array([q[index[n]] for n in model.joint_names])
