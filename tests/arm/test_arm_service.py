"""The arm service as a real subprocess over real Zenoh (a router opened by the test).

The first test needs no sim: malformed requests and unreachable targets fail before execution.
The second starts the real sim service (physics only, no rendering) on the same router to
exercise planning, execution on the simulated UR5, verification and the joint-state relay.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.arm.poses import tcp_down
from zgrasp.common.keys import Keys
from zgrasp.common.messages import (
    JointState,
    MoveRequest,
    MoveResult,
    StateRequest,
    encode,
)
from zgrasp.common.messages.fields import as_pose
from zgrasp.common.robot_model import load_robot_model
from zgrasp.common.transport import ROUTER_ENV, Latest, RemoteError, open_router, open_session, request, wait_alive
from zgrasp.services.arm.ik import pose_error
from zgrasp.stack import free_loopback_endpoint

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def stack():
    endpoint = free_loopback_endpoint()
    router = open_router(endpoint)
    robot = f"armtest{os.getpid()}"
    env = dict(os.environ, **{ROUTER_ENV: endpoint, "PYTHONPATH": str(REPO)})
    proc = subprocess.Popen(
        [sys.executable, "-m", "zgrasp.services.arm.service", "--robot", robot, "--set", "state_timeout_s=0.5"],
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


@pytest.fixture(scope="module")
def sim(stack):
    proc, client, keys, endpoint = stack
    env = dict(os.environ, **{ROUTER_ENV: endpoint, "PYTHONPATH": str(REPO)})
    sim_proc = subprocess.Popen([sys.executable, "-m", "zgrasp.services.sim.service", "--robot", keys.robot, "--no-render"],
                                cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        if wait_alive(client, [keys.alive("sim")], timeout_s=60.0):
            sim_proc.kill()
            pytest.fail(f"sim service never came up: {sim_proc.communicate(timeout=5)[0]}")
        yield sim_proc
    finally:
        sim_proc.terminate()
        try:
            sim_proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            sim_proc.kill()


def sim_joints(client, keys) -> np.ndarray:
    return request(client, keys.sim("arm/state"), StateRequest(), JointState, timeout_s=10.0).positions


def test_moves_executed_on_the_simulated_arm(stack, sim):
    proc, client, keys, endpoint = stack
    model = load_robot_model()
    states = Latest(client, keys.arm_joint_states, JointState)
    T = tcp_down(0.55, 0.1, 0.12, yaw=0.4)
    res = move(client, keys, T)
    assert res.ok, res
    assert res.code == "ok" and res.waypoints > 2
    assert pose_error(model.tcp_pose(sim_joints(client, keys)), T)[0] < 1e-3
    # linear, slower: straight down, the TCP stays on the line
    T2 = tcp_down(0.55, 0.1, 0.05, yaw=0.4)
    res = move(client, keys, T2, motion="linear", speed_scale=0.5)
    assert res.ok, res
    dp, da = pose_error(model.tcp_pose(sim_joints(client, keys)), T2)
    assert dp < 1e-3 and da < np.deg2rad(0.5)
    # the sensor frame
    Ts = model.sensor_pose(np.array(model.home_joints_rad))
    res = move(client, keys, Ts, frame="sensor")
    assert res.ok, res
    dp, da = pose_error(model.sensor_pose(sim_joints(client, keys)), Ts)
    assert dp < 1e-3 and da < np.deg2rad(0.5)
    # through the table: refused before execution, the arm does not move
    before = sim_joints(client, keys)
    res = move(client, keys, tcp_down(0.5, 0.0, -0.03))
    assert not res.ok and res.code == "collision", res
    np.testing.assert_allclose(sim_joints(client, keys), before, atol=1e-6)
    # joint states: the arm republishes what the sim reports
    relayed = states.wait(5.0) or states.value
    assert relayed is not None, "the arm never relayed the sim's joint states"
    np.testing.assert_allclose(relayed.positions, sim_joints(client, keys), atol=1e-4)
    assert proc.poll() is None and sim.poll() is None
