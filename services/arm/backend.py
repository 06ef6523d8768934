"""What the arm service drives: a backend that reports joints and executes joint trajectories.

The backends themselves live in ``services/arm/backends/`` (``sim``: the sim's hardware keys over
Zenoh; ``ur_rtde``: a UR controller over RTDE), chosen by ``backend`` in ``config/arm.toml``.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from zgrasp.common.messages import ExecutionResult, JointState, JointTrajectory
from zgrasp.common.robot_model import RobotModel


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
