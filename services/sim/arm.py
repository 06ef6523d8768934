"""The arm's PD drives: trajectory checks, tracking at the physics rate, settling, protective stops."""

from __future__ import annotations

import numpy as np

from zgrasp.common.messages import ExecutionResult
from zgrasp.common.robot_model import RobotModel
from zgrasp.services.sim.errors import BadTrajectory
from zgrasp.services.sim.params import SimParams
from zgrasp.services.sim.physics import Physics
from zgrasp.services.sim.robot import SimRobot

PROTECTIVE_STOP_HOLD_S = 0.1  # let the arm come to rest on its stopped targets before replying
MOVE_SPEED_FRACTION = 0.5  # move_joints: peak speed as a fraction of each joint's limit
MOVE_MIN_DURATION_S = 0.2
QUINTIC_PEAK_TO_MEAN_SPEED = 1.875
WRIST_SHAKE_JOINTS = [3, 5]  # wrist 1 and wrist 3


class ArmController:
    """PD targets for the six arm joints; ``target`` is where the arm is told to stay when idle."""

    def __init__(self, robot: SimRobot, rm: RobotModel, p: SimParams, physics: Physics):
        self._robot = robot
        self._rm = rm
        self._params = p
        self._physics = physics
        self.target: np.ndarray | None = None
        self._setters = [(j.set_drive_target, j.set_drive_velocity_target) for j in robot.arm_joints]

    def qpos(self) -> np.ndarray:
        return self._robot.qpos()[self._robot.arm_idx]

    def qvel(self) -> np.ndarray:
        return self._robot.qvel()[self._robot.arm_idx]

    def drive(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Set the drives' position and velocity targets without changing ``target``."""
        for (set_target, set_velocity), qi, vi in zip(self._setters, np.asarray(q).tolist(), np.asarray(qd).tolist()):
            set_target(qi)
            set_velocity(vi)

    def hold_at(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        self.drive(q, np.zeros(6) if qd is None else qd)
        self.target = q

    def validate(self, times: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return validate_trajectory(times, positions, self.qpos(), self._rm, self._params, self._physics.dt)

    def execute(self, times: np.ndarray, positions: np.ndarray) -> ExecutionResult:
        """Track the trajectory (linear interpolation at the physics rate as PD targets), then settle on its end."""
        p = self._params
        times, positions = self.validate(times, positions)
        t_start = self._physics.sim_time_s
        max_err = 0.0
        for q, qd in zip(*tracking_targets(times, positions, self._physics.dt)):
            self.hold_at(q, qd)
            self._physics.step()
            err = np.abs(self.qpos() - q)
            worst = float(err.max())
            max_err = max(max_err, worst)
            if worst > p.execute_abort_error_rad:
                return self._protective_stop(err, t_start, max_err)
        return self._settle_on(positions[-1], t_start, max_err)

    def _settle_on(self, goal: np.ndarray, t_start: float, max_err: float) -> ExecutionResult:
        p = self._params
        self.hold_at(goal)
        for _ in range(int(round(p.execute_settle_s / self._physics.dt))):
            err = np.abs(self.qpos() - goal)
            if err.max() <= p.execute_goal_tolerance_rad and np.abs(self.qvel()).max() < p.execute_settle_velocity_rad_s:
                break
            self._physics.step()
        err = np.abs(self.qpos() - goal)
        ok = bool(err.max() <= p.execute_goal_tolerance_rad)
        reason = "" if ok else (f"{self._rm.joint_names[int(err.argmax())]} stopped {err.max():.4f} rad from the goal "
                                f"(tolerance {p.execute_goal_tolerance_rad} rad): blocked?")
        return ExecutionResult(final_positions=self.qpos(), max_tracking_error_rad=max_err, ok=ok, reason=reason,
                               duration_s=self._physics.sim_time_s - t_start)

    def _protective_stop(self, err: np.ndarray, t_start: float, max_err: float) -> ExecutionResult:
        self.hold_at(self.qpos())
        self._physics.hold(PROTECTIVE_STOP_HOLD_S)
        j = int(err.argmax())
        return ExecutionResult(
            final_positions=self.qpos(), max_tracking_error_rad=max_err, ok=False,
            reason=(f"protective stop: {self._rm.joint_names[j]} tracking error {err[j]:.3f} rad over "
                    f"{self._params.execute_abort_error_rad} rad (collision?)"),
            duration_s=self._physics.sim_time_s - t_start)

    def move_joints(self, q: np.ndarray, duration_s: float | None = None, rate_hz: float = 100.0) -> ExecutionResult:
        """A smooth (quintic) joint move from here to ``q``."""
        q0, q = self.qpos(), np.asarray(q, dtype=np.float64)
        vmax = np.asarray(self._rm.joint_max_velocity_rad_s) * MOVE_SPEED_FRACTION
        if duration_s is None:
            duration_s = max(MOVE_MIN_DURATION_S, float(np.max(QUINTIC_PEAK_TO_MEAN_SPEED * np.abs(q - q0) / vmax)))
        n = max(2, int(np.ceil(duration_s * rate_hz)) + 1)
        s = np.linspace(0.0, 1.0, n)
        blend = 10 * s**3 - 15 * s**4 + 6 * s**5
        return self.execute(s * duration_s, q0 + blend[:, None] * (q - q0))

    def shake_wrist(self, base: np.ndarray, k: int) -> None:
        """Step ``k`` of the verdict's wrist shake about ``base`` (``target`` stays ``base``)."""
        p, dt = self._params, self._physics.dt
        w = 2 * np.pi * p.verdict_shake_hz
        off = p.verdict_shake_amplitude_rad * np.sin(w * k * dt)
        q, qd = base.copy(), np.zeros(6)
        q[WRIST_SHAKE_JOINTS] += off
        qd[WRIST_SHAKE_JOINTS] = p.verdict_shake_amplitude_rad * w * np.cos(w * k * dt)
        self.drive(q, qd)


def tracking_targets(times: np.ndarray, positions: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Per physics step: the linearly interpolated position targets and their segment's velocity."""
    n_steps = int(np.ceil(times[-1] / dt - 1e-9))
    ts = np.arange(1, n_steps + 1) * dt
    targets = np.stack([np.interp(ts, times, positions[:, j]) for j in range(positions.shape[1])], axis=1)
    if len(times) < 2:
        return targets, np.zeros_like(targets)
    seg = np.clip(np.searchsorted(times, ts, side="left") - 1, 0, len(times) - 2)
    slopes = np.diff(positions, axis=0) / np.diff(times)[:, None]
    return targets, slopes[seg]


# --- trajectory checks ------------------------------------------------------------------------------------
def validate_trajectory(times: np.ndarray, positions: np.ndarray, q0: np.ndarray, rm: RobotModel, p: SimParams,
                        dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The trajectory with the current position ``q0`` at t = 0; raises BadTrajectory with the reason."""
    times = np.asarray(times, dtype=np.float64)
    positions = np.asarray(positions, dtype=np.float64)
    _check_shapes(times, positions, rm, p)
    _check_times(times, p)
    _check_joint_limits(positions, rm, p)
    times, positions = _start_at(times, positions, q0, rm, p, dt)
    _check_speeds(times, positions, rm, p)
    return times, positions


def _check_shapes(times: np.ndarray, positions: np.ndarray, rm: RobotModel, p: SimParams) -> None:
    n = len(rm.joint_names)
    if times.ndim != 1 or len(times) == 0:
        raise BadTrajectory("times must be a non-empty 1-D array")
    if positions.ndim != 2 or positions.shape[1] != n:
        raise BadTrajectory(f"positions must be (N, {n}) for the {n} arm joints, got shape {positions.shape}")
    if positions.shape[0] != len(times):
        raise BadTrajectory(f"{len(times)} times but {positions.shape[0]} waypoints")
    if len(times) > p.trajectory_max_waypoints:
        raise BadTrajectory(f"{len(times)} waypoints, over the cap of {p.trajectory_max_waypoints}")
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions))):
        raise BadTrajectory("trajectory has NaN or infinite values")


def _check_times(times: np.ndarray, p: SimParams) -> None:
    if times[0] < 0:
        raise BadTrajectory(f"times must start at >= 0 s, got {times[0]}")
    if np.any(np.diff(times) <= 0):
        i = int(np.argmax(np.diff(times) <= 0))
        raise BadTrajectory(f"times must increase strictly: t[{i}] = {times[i]} then t[{i + 1}] = {times[i + 1]}")
    if times[-1] > p.trajectory_max_duration_s:
        raise BadTrajectory(f"trajectory lasts {times[-1]:.1f} s, over the cap of {p.trajectory_max_duration_s:.1f} s")


def _check_joint_limits(positions: np.ndarray, rm: RobotModel, p: SimParams) -> None:
    lo = np.asarray(rm.joint_lower_rad) - p.trajectory_limit_margin_rad
    hi = np.asarray(rm.joint_upper_rad) + p.trajectory_limit_margin_rad
    bad = (positions < lo) | (positions > hi)
    if np.any(bad):
        i, j = map(int, np.argwhere(bad)[0])
        raise BadTrajectory(f"waypoint {i}: {rm.joint_names[j]} = {positions[i, j]:.4f} rad is outside its limits "
                            f"[{rm.joint_lower_rad[j]}, {rm.joint_upper_rad[j]}]")


def _start_at(times: np.ndarray, positions: np.ndarray, q0: np.ndarray, rm: RobotModel, p: SimParams,
              dt: float) -> tuple[np.ndarray, np.ndarray]:
    """A first waypoint within half a step of t = 0 must match ``q0`` (and becomes it); otherwise ``q0`` is prepended."""
    if times[0] < 0.5 * dt:
        err = np.abs(positions[0] - q0)
        if np.max(err) > p.trajectory_start_tolerance_rad:
            j = int(np.argmax(err))
            raise BadTrajectory(f"trajectory starts at t=0 with {rm.joint_names[j]} = {positions[0, j]:.4f} rad but the "
                                f"arm is at {q0[j]:.4f} rad (tolerance {p.trajectory_start_tolerance_rad} rad)")
        times, positions = times.copy(), positions.copy()
        times[0] = 0.0
        positions[0] = q0
        return times, positions
    return np.concatenate([[0.0], times]), np.vstack([q0, positions])


def _check_speeds(times: np.ndarray, positions: np.ndarray, rm: RobotModel, p: SimParams) -> None:
    if len(times) < 2:
        return
    vel = np.abs(np.diff(positions, axis=0)) / np.diff(times)[:, None]
    vmax = np.asarray(rm.joint_max_velocity_rad_s) * p.trajectory_velocity_margin
    over = vel > vmax
    if np.any(over):
        i, j = map(int, np.argwhere(over)[0])
        raise BadTrajectory(f"segment {i}: {rm.joint_names[j]} would move at {vel[i, j]:.2f} rad/s, over its "
                            f"limit of {rm.joint_max_velocity_rad_s[j]} rad/s")
