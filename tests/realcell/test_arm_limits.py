"""Trajectory -> RTDE servoJ commands, and the caps every arm backend is held to: joint speed and
acceleration from config/arm.toml, the TCP workspace box and TCP speed. Over a cap: refused."""

import numpy as np
import pytest

from zgrasp.common.messages import JointTrajectory
from zgrasp.common.robot_model import load_robot_model
from zgrasp.services.arm.backends import ArmContext
from zgrasp.services.arm.backends.jerk import jerk_limited_commands, planned_speed_fraction, straight_line
from zgrasp.services.arm.backends.limits import trajectory_violation
from zgrasp.services.arm.backends.ur_rtde import (
    URRtdeBackend,
    URRtdeConfig,
    controller_fault,
    servo_commands,
    servo_violation,
    stream,
)
from zgrasp.services.arm.params import load_arm_params
from zgrasp.services.arm.trajectory import joint_limits, time_parameterize

MODEL = load_robot_model()
PARAMS = load_arm_params()
HOME = np.asarray(MODEL.home_joints_rad)


def planned(delta_rad: float, speed_scale: float = 1.0) -> JointTrajectory:
    """A time-parameterised move of every joint by ``delta_rad`` from home, as the arm service plans it."""
    vmax, amax = joint_limits(MODEL, PARAMS, speed_scale)
    return time_parameterize(np.stack([HOME, HOME + delta_rad]), vmax, amax, PARAMS.trajectory_dt_s)


def test_servo_commands_resample_at_the_controller_period_and_end_exactly():
    traj = planned(0.3)
    cmds = servo_commands(traj, 0.002)
    T = traj.times[-1]
    assert len(cmds) == int(np.ceil(T / 0.002)) + 1
    np.testing.assert_array_equal(cmds[-1], traj.positions[-1])
    np.testing.assert_allclose(cmds[0], traj.positions[0])
    k = 5 * 3  # t = 0.03 s: the trajectory's fourth sample
    np.testing.assert_allclose(cmds[k], traj.positions[3], atol=1e-12)
    np.testing.assert_allclose(cmds[k + 2], 0.6 * traj.positions[3] + 0.4 * traj.positions[4], atol=1e-12)
    assert servo_violation(traj, cmds, 0.002, MODEL, PARAMS) == ""


def test_a_planned_trajectory_is_within_the_caps():
    assert trajectory_violation(planned(0.5), MODEL, PARAMS) == ""


def test_too_fast_for_the_configured_joint_speed_is_refused():
    traj = planned(0.5)
    fast = JointTrajectory(times=traj.times / 3.0, positions=traj.positions)  # 3x the speed, 9x the acceleration
    why = trajectory_violation(fast, MODEL, PARAMS)
    assert "velocity" in why and "over the cap" in why
    cmds = servo_commands(fast, 0.002)
    assert "servo velocity" in servo_violation(fast, cmds, 0.002, MODEL, PARAMS)


def test_acceleration_over_the_cap_is_refused_even_at_allowed_speed():
    q = np.stack([HOME, HOME + 0.005, HOME + 0.010])  # 0 -> 0.5 rad/s in one 10 ms step: 50 rad/s^2
    why = trajectory_violation(JointTrajectory(times=np.array([0.0, 0.01, 0.02]), positions=q), MODEL, PARAMS)
    assert "acceleration" in why


def test_leaving_the_workspace_box_and_tcp_speed_cap_are_refused():
    traj = planned(0.5)
    tight = PARAMS.model_copy(update={"workspace_max_xyz_m": [1.2, 1.2, 0.2]})
    tcp_z = (MODEL.flange_pose(HOME) @ MODEL.T_flange_tcp)[2, 3]
    assert tcp_z > 0.2  # home is above the lowered ceiling
    assert "leaves the workspace" in trajectory_violation(traj, MODEL, tight)
    slow = PARAMS.model_copy(update={"max_tcp_speed_m_s": 0.05})
    assert "TCP speed" in trajectory_violation(traj, MODEL, slow)


class Controller:
    """Stand-in for ur-rtde's RTDEControl/RTDEReceive: records servoJ targets, follows them
    exactly; can stop (protective, emergency), disconnect, or raise as a dropped connection does."""

    def __init__(self, stop_after: int | None = None, fault: str = "protective", q=HOME):
        self.sent, self.stop_after, self.fault, self.stopped = [], stop_after, fault, False
        self.q = np.array(q, float)

    def getActualQ(self):
        return self.q.tolist()

    def isConnected(self):
        return not (self.fault == "disconnect" and self._tripped())

    def isEmergencyStopped(self):
        return self.fault == "emergency" and self._tripped()

    def isProtectiveStopped(self):
        return self.fault == "protective" and self._tripped()

    def _tripped(self):
        return self.stop_after is not None and len(self.sent) >= self.stop_after

    def initPeriod(self):
        return 0

    def servoJ(self, q, speed, accel, dt, lookahead, gain):
        if self.fault == "raise" and self._tripped():
            raise RuntimeError("RTDE control: connection reset")
        self.sent.append((q, dt, lookahead, gain))
        self.q = np.array(q, float)

    def waitPeriod(self, t0):
        pass

    def servoStop(self):
        self.stopped = True


def test_stream_sends_every_command_with_the_configured_servo_settings():
    c, cmds = Controller(), servo_commands(planned(0.2), 0.002)
    ok, why = stream(c, c, cmds, URRtdeConfig(robot_ip="10.0.0.2", servo_lookahead_s=0.05, servo_gain=500))
    assert ok and why == "" and c.stopped
    assert len(c.sent) == len(cmds) and c.sent[-1][0] == cmds[-1].tolist()
    assert c.sent[0][1:] == (0.002, 0.05, 500)


@pytest.mark.parametrize(("fault", "message"), [("protective", "protective stop"), ("emergency", "emergency stop"),
                                                ("disconnect", "RTDE connection to the controller lost")])
def test_a_stop_or_disconnect_ends_the_move_as_a_failure_without_retrying(fault, message):
    c, cmds = Controller(stop_after=10, fault=fault), servo_commands(planned(0.2), 0.002)
    ok, why = stream(c, c, cmds, URRtdeConfig(robot_ip="10.0.0.2"))
    assert not ok and why == message and c.stopped
    assert len(c.sent) == 10  # nothing sent after the stop
    assert controller_fault(c, c) == message


def test_only_straight_joint_moves_count_as_straight():
    assert straight_line(planned(0.3))
    vmax, amax = joint_limits(MODEL, PARAMS)
    corner = np.stack([HOME, HOME + [0.3, 0, 0, 0, 0, 0], HOME + [0.3, 0.3, 0, 0, 0, 0]])
    assert not straight_line(time_parameterize(corner, vmax, amax, PARAMS.trajectory_dt_s))


def test_jerk_limited_stream_keeps_the_path_and_every_limit():
    traj = planned(0.4, speed_scale=0.5)
    vmax, amax = joint_limits(MODEL, PARAMS)
    jmax = np.full(6, 40.0)
    period = 0.002
    cmds = jerk_limited_commands(traj, period, vmax, amax, jmax)
    q0, q1 = traj.positions[0], traj.positions[-1]
    np.testing.assert_allclose(cmds[0], q0, atol=1e-12)
    np.testing.assert_array_equal(cmds[-1], q1)
    s = (cmds - q0) @ (q1 - q0) / ((q1 - q0) @ (q1 - q0))
    assert np.max(np.abs(cmds - (q0 + s[:, None] * (q1 - q0)))) < 1e-9  # on the collision-checked line
    v_frac, a_frac = planned_speed_fraction(traj, vmax, amax)
    assert 0.4 < v_frac < 0.5  # planned at half speed
    vel = np.diff(cmds, axis=0) / period
    acc = np.diff(vel, axis=0) / period
    jerk = np.diff(acc, axis=0) / period
    assert np.all(np.abs(vel) <= vmax * v_frac * (1 + 1e-6))
    assert np.all(np.abs(acc) <= amax * a_frac * (1 + 1e-3))
    assert np.all(np.abs(jerk) <= jmax * a_frac * (1 + 1e-2))
    assert len(cmds) * period >= traj.times[-1]  # a jerk limit only ever slows a move
    assert servo_violation(traj, cmds, period, MODEL, PARAMS, smooth=True) == ""


def backend(controller: Controller) -> URRtdeBackend:
    context = ArmContext(None, None, PARAMS, MODEL)
    return URRtdeBackend(URRtdeConfig(robot_ip="10.0.0.2", jerk_limited=False), context, (controller, controller))


def test_execute_streams_the_trajectory_and_reports_where_the_arm_ended():
    c, traj = Controller(), planned(0.2)
    res = backend(c).execute(traj)
    assert res.ok and res.reason == "" and len(c.sent) == len(servo_commands(traj, 0.002))
    np.testing.assert_array_equal(res.final_positions, traj.positions[-1])


def test_execute_refuses_when_the_arm_is_not_at_the_start():
    c = Controller(q=HOME + 0.05)
    res = backend(c).execute(planned(0.2))
    assert not res.ok and "from the trajectory's start" in res.reason and c.sent == []


@pytest.mark.parametrize(("fault", "message"), [("protective", "protective stop"),
                                                ("raise", "UR controller at 10.0.0.2: RTDE control: connection reset")])
def test_execute_reports_a_stop_or_a_dropped_connection_as_a_failed_move(fault, message):
    c = Controller(stop_after=25, fault=fault)
    res = backend(c).execute(planned(0.2))
    assert not res.ok and res.reason == message and len(c.sent) == 25
