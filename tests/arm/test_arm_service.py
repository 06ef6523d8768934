"""The arm service as a real subprocess over real Zenoh (a router opened by the test).

The first test needs no sim: malformed requests and unreachable targets fail before execution.
The second stands in for the sim's hardware keys with a kinematic stand-in served from the test
process over the same router (it "executes" a trajectory by jumping to its last sample, after
checking the trajectory against the joint limits), to exercise planning, execution, verification
and the joint-state relay end to end.
"""

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from common.keys import Keys
from common.messages import (
    ExecutionResult, JointState, JointTrajectory, MoveRequest, MoveResult, StateRequest, encode,
)
from common.messages.fields import as_pose
from common.robot_model import load_robot_model
from common.transport import ROUTER_ENV, Latest, RemoteError, open_router, open_session, publisher, request, serve, wait_alive
from services.arm.ik import pose_error

REPO = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def tcp_down(x, y, z, yaw=0.0):
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [x, y, z]
    return T


@pytest.fixture(scope="module")
def stack():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_router(endpoint)
    robot = f"armtest{os.getpid()}"
    env = dict(os.environ, **{ROUTER_ENV: endpoint, "PYTHONPATH": str(REPO)})
    proc = subprocess.Popen(
        [sys.executable, "-m", "services.arm.service", "--robot", robot, "--set", "state_timeout_s=0.5"],
        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    client = open_session(endpoint)
    keys = Keys(robot)
    try:
        missing = wait_alive(client, [keys.alive("arm")], timeout_s=20.0)
        if missing:
            proc.kill()
            pytest.fail(f"arm service never came up: {proc.communicate(timeout=5)[0]}")
        yield proc, client, keys, endpoint
    finally:
        proc.terminate()
        try:
            out = proc.communicate(timeout=10)[0]
        except subprocess.TimeoutExpired:
            proc.kill()
            out = proc.communicate()[0]
        client.close()
        router.close()
        print(out)


def first_reply(client, key, payload, attachment=None):
    """The first reply to a raw query (not waiting for the query's final message)."""
    replies = client.get(key, payload=payload, attachment=attachment, timeout=5.0)
    return next(iter(replies), None)


def move(client, keys, T, **kw) -> MoveResult:
    return request(client, keys.arm_move, MoveRequest(target=as_pose(T), **kw), MoveResult, timeout_s=30.0)


def test_bad_requests_and_unreachable_targets_without_a_sim(stack):
    proc, client, keys, endpoint = stack
    # garbage bytes with no header
    reply = first_reply(client, keys.arm_move, b"\x00garbage")
    assert reply is not None and reply.ok is None
    assert b"bad_request" in reply.err.payload.to_bytes()
    # the wrong message type
    with pytest.raises(RemoteError) as e:
        request(client, keys.arm_move, StateRequest(), MoveResult, timeout_s=5.0)
    assert e.value.code == "bad_request"
    # a target that is not a rigid transform (skipping the client-side validation)
    bad = MoveRequest.model_construct(target=[[2.0, 0, 0, 0.5], [0, 1, 0, 0], [0, 0, 1, 0.3], [0, 0, 0, 1]],
                                      frame="tcp", motion="free", speed_scale=1.0, allow_contact=False)
    payload, attachment = encode(bad)
    reply = first_reply(client, keys.arm_move, payload, attachment)
    assert reply is not None and reply.ok is None and b"bad_request" in reply.err.payload.to_bytes()
    assert proc.poll() is None  # still running

    far = np.eye(4)
    far[:3, 3] = [2.0, 0.0, 0.3]
    for frame in ("tcp", "sensor"):
        res = move(client, keys, far, frame=frame)
        assert not res.ok and res.code == "unreachable", res
    # a reachable target with no sim: no joint state to start from
    res = move(client, keys, tcp_down(0.5, 0.0, 0.2))
    assert not res.ok and res.code == "timeout", res
    assert proc.poll() is None


class KinematicStandIn:
    """Serves the sim's arm keys: state, and execute = check the limits, then jump to the end."""

    def __init__(self, session, keys, model):
        self.model = model
        self.q = np.array(model.home_joints_rad)
        self.trajectories = []
        self.violations = []
        self._q = [
            serve(session, keys.sim("arm/state"), StateRequest, self.state),
            serve(session, keys.sim("arm/execute"), JointTrajectory, self.execute),
        ]
        self.pub = publisher(session, keys.sim("joint_states"))

    def state(self, _req):
        return JointState(names=self.model.joint_names, positions=self.q.copy(), velocities=np.zeros(6), stamp=time.time())

    def execute(self, traj):
        t, Q = traj.times, traj.positions
        v = np.diff(Q, axis=0) / np.diff(t)[:, None]
        if np.any(np.abs(v) > np.array(self.model.joint_max_velocity_rad_s) + 1e-9):
            self.violations.append("velocity")
        if np.max(np.abs(Q[0] - self.q)) > 1e-6:
            self.violations.append("start")
        self.trajectories.append(traj)
        self.q = Q[-1].copy()
        return ExecutionResult(final_positions=self.q.copy(), max_tracking_error_rad=0.0, ok=True, duration_s=float(t[-1]))

    def close(self):
        for q in self._q:
            q.undeclare()


def test_moves_executed_on_a_kinematic_stand_in(stack):
    proc, client, keys, endpoint = stack
    model = load_robot_model()
    sim_session = open_session(endpoint)
    sim = KinematicStandIn(sim_session, keys, model)
    states = Latest(client, keys.arm_joint_states, JointState)
    try:
        time.sleep(0.5)
        T = tcp_down(0.55, 0.1, 0.12, yaw=0.4)
        res = move(client, keys, T)
        assert res.ok, res
        assert res.code == "ok" and res.waypoints > 2
        assert pose_error(model.tcp_pose(sim.q), T)[0] < 1e-4
        # linear, slower
        T2 = tcp_down(0.55, 0.1, 0.05, yaw=0.4)
        res = move(client, keys, T2, motion="linear", speed_scale=0.5)
        assert res.ok, res
        P = np.array([model.tcp_pose(q)[:3, 3] for q in sim.trajectories[-1].positions])
        assert np.max(np.abs(P[:, :2] - [0.55, 0.1])) < 1e-3  # straight down
        # the sensor frame
        Ts = model.sensor_pose(np.array(model.home_joints_rad))
        res = move(client, keys, Ts, frame="sensor")
        assert res.ok, res
        dp, da = pose_error(model.sensor_pose(sim.q), Ts)
        assert dp < 1e-4 and da < 1e-4
        # through the table: refused before execution
        n = len(sim.trajectories)
        res = move(client, keys, tcp_down(0.5, 0.0, -0.03))
        assert not res.ok and res.code == "collision", res
        assert len(sim.trajectories) == n
        assert sim.violations == []
        # joint states: the relay republishes what the sim publishes
        marker = JointState(names=model.joint_names, positions=sim.q.copy(), velocities=np.zeros(6), stamp=1.0, seq=424242)
        got = None
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and got is None:
            sim.pub(marker)
            msg = states.wait(0.2, after_count=states.count)
            if msg is not None and msg.seq == 424242:
                got = msg
        assert got is not None, "the arm never relayed the sim's joint states"
        np.testing.assert_allclose(got.positions, sim.q)
        assert proc.poll() is None
    finally:
        sim.close()
        sim_session.close()
