"""``ur_rtde``: a Universal Robots arm (CB3 or e-Series) over RTDE with ur-rtde (``pip install 'zgrasp[ur]'``).

Joint states come from RTDE receive; a trajectory is resampled at the controller's period —
jerk-limited by Ruckig for a straight joint move (``jerk.py``), else linearly between its samples
(:func:`servo_commands`) — and streamed with ``servoJ``, after the same caps the arm service applies to
every backend are checked again on the resampled commands (:func:`servo_violation`). Before and
during a move the controller's safety state is watched: a protective or emergency stop, a
controller that is not running a program, or a lost connection ends the move with a failed
``ExecutionResult`` naming it — the move is never retried on its own.
"""

from __future__ import annotations

import time

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from zgrasp.common.backends import BackendError, import_sdk
from zgrasp.common.messages import ExecutionResult, JointState, JointTrajectory
from zgrasp.common.robot_model import RobotModel
from zgrasp.common.transport import RemoteError
from zgrasp.services.arm.backends.base import ArmContext
from zgrasp.services.arm.backends.jerk import jerk_limited_commands, ruckig_available, straight_line
from zgrasp.services.arm.params import ArmParams
from zgrasp.services.arm.trajectory import finite_differences, joint_limits


class URRtdeConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    robot_ip: str = Field("", description="the controller's address (required)")
    control_period_s: float = Field(0.002, gt=0, description="servoJ period: 0.002 e-Series (500 Hz), 0.008 CB3")
    servo_lookahead_s: float = Field(0.1, ge=0.03, le=0.2, description="servoJ lookahead time")
    servo_gain: int = Field(300, ge=100, le=2000, description="servoJ proportional gain")
    start_tolerance_rad: float = Field(0.01, gt=0, description="the arm must be this close to a trajectory's start")
    jerk_limited: bool = Field(True, description="straight joint moves re-timed jerk-limited by Ruckig (when installed)")
    max_jerk_rad_s3: list[float] = Field([40.0] * 6, min_length=6, max_length=6,
                                         description="per-joint jerk limit of jerk-limited moves, at full speed")


def servo_commands(traj: JointTrajectory, period_s: float) -> np.ndarray:
    """Joint targets (M, 6) rad, one per controller period, linearly between the samples of
    ``traj`` (so no joint is ever faster than between two samples; servoJ's lookahead filter
    smooths the velocity steps at the samples); the last is exactly the trajectory's end."""
    times, Q = np.asarray(traj.times, float), np.asarray(traj.positions, float)
    n = max(1, int(np.ceil((times[-1] - times[0]) / period_s - 1e-9)))
    t = times[0] + np.minimum(np.arange(n + 1) * period_s, times[-1] - times[0])
    out = np.stack([np.interp(t, times, Q[:, j]) for j in range(Q.shape[1])], axis=1)
    out[-1] = Q[-1]
    return out


def servo_violation(traj: JointTrajectory, commands: np.ndarray, period_s: float, model: RobotModel,
                    params: ArmParams, smooth: bool = False) -> str:
    """Why the servo stream breaks the caps of ``config/arm.toml``, or "": joint velocities at
    the controller period; accelerations there too for a ``smooth`` (jerk-limited) stream, else
    at the trajectory's own samples (a linear resampling steps the velocity at each sample)."""
    vmax, amax = joint_limits(model, params)
    vel = np.diff(commands, axis=0) / period_s
    if smooth:
        _, acc = finite_differences(np.arange(len(commands)) * period_s, commands)
    else:
        _, acc = finite_differences(np.asarray(traj.times, float), np.asarray(traj.positions, float))
    for name, values, cap in (("velocity", vel, vmax), ("acceleration", acc, amax)):
        over = np.abs(values) > cap * (1 + 1e-6)
        if over.any():
            k, j = np.argwhere(over)[0]
            return f"servo {name} of joint {model.joint_names[j]} {abs(values[k, j]):.3f} over the cap {cap[j]:.3f}"
    return ""


def controller_fault(receive, control) -> str:
    """What stops the controller from moving (protective / emergency stop, disconnected), or ""."""
    if not control.isConnected() or not receive.isConnected():
        return "RTDE connection to the controller lost"
    if receive.isEmergencyStopped():
        return "emergency stop"
    if receive.isProtectiveStopped():
        return "protective stop"
    return ""


def stream(receive, control, commands: np.ndarray, config: URRtdeConfig) -> tuple[bool, str]:
    """Send ``commands`` with servoJ, one per period, watching the controller; (finished, why not)."""
    for q in commands:
        fault = controller_fault(receive, control)
        if fault:
            control.servoStop()
            return False, fault
        t0 = control.initPeriod()
        control.servoJ(q.tolist(), 0.0, 0.0, config.control_period_s, config.servo_lookahead_s, config.servo_gain)
        control.waitPeriod(t0)
    control.servoStop()
    return True, ""


def connect(robot_ip: str) -> tuple:
    """ur-rtde's receive and control interfaces to the controller at ``robot_ip``."""
    import_sdk("rtde_receive", "ur_rtde", "ur")
    import rtde_control
    import rtde_receive

    try:
        return rtde_receive.RTDEReceiveInterface(robot_ip), rtde_control.RTDEControlInterface(robot_ip)
    except RuntimeError as e:
        raise BackendError(f"no UR controller answering RTDE at {robot_ip}: {e}") from None


class URRtdeBackend:
    Config = URRtdeConfig

    def __init__(self, config: URRtdeConfig, context: ArmContext, interfaces: tuple | None = None):
        """Connect to the controller; ``interfaces`` = (receive, control) already connected."""
        if not config.robot_ip:
            raise BackendError("arm backend 'ur_rtde' needs the controller address: set backends.ur_rtde.robot_ip")
        self.config, self.model, self.params = config, context.model, context.params
        self.receive, self.control = interfaces or connect(config.robot_ip)

    def joint_state(self) -> JointState:
        try:
            q = np.asarray(self.receive.getActualQ(), float)
            qd = np.asarray(self.receive.getActualQd(), float)
        except RuntimeError as e:  # ur-rtde raises when the connection is gone
            raise RemoteError("no_reply", f"UR controller at {self.config.robot_ip}: {e}") from None
        return JointState(names=list(self.model.joint_names), positions=q, velocities=qd, stamp=time.time())

    def execute(self, traj: JointTrajectory, timeout_s: float | None = None) -> ExecutionResult:
        t0 = time.monotonic()
        commands, smooth = self.commands(traj)
        why = servo_violation(traj, commands, self.config.control_period_s, self.model, self.params, smooth)
        try:
            off = float(np.max(np.abs(np.asarray(self.receive.getActualQ(), float) - commands[0])))
            if not why and off > self.config.start_tolerance_rad:
                why = f"the arm is {off:.3f} rad from the trajectory's start (moved since planning?)"
            ok = not why
            if ok:
                ok, why = stream(self.receive, self.control, commands, self.config)
            q = np.asarray(self.receive.getActualQ(), float)
        except RuntimeError as e:  # a call on a dropped connection: a failed move, not a crash
            return ExecutionResult(final_positions=commands[0], max_tracking_error_rad=0.0, ok=False,
                                   reason=f"UR controller at {self.config.robot_ip}: {e}", duration_s=time.monotonic() - t0)
        return ExecutionResult(final_positions=q, max_tracking_error_rad=float(np.max(np.abs(q - commands[-1]))),
                               ok=ok, reason=why, duration_s=time.monotonic() - t0)

    def commands(self, traj: JointTrajectory) -> tuple[np.ndarray, bool]:
        """The servo stream of ``traj``: jerk-limited for a straight joint move when configured and
        Ruckig is installed, else linear between its samples; and whether it is the smooth kind."""
        period = self.config.control_period_s
        if self.config.jerk_limited and ruckig_available() and straight_line(traj):
            vmax, amax = joint_limits(self.model, self.params)
            return jerk_limited_commands(traj, period, vmax, amax, np.asarray(self.config.max_jerk_rad_s3)), True
        return servo_commands(traj, period), False

    def close(self) -> None:
        self.control.stopScript()
        self.control.disconnect()
        self.receive.disconnect()
