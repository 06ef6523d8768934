"""The sim service as a real process behind a real router: answers, refuses bad input, keeps running."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from common.keys import Keys
from common.messages import (
    DepthFrame, ExecutionResult, FrameRequest, GripperDrive, GripperState, GroundTruth, GroundTruthRequest,
    JointState, JointTrajectory, SceneInfo, SceneReset, StateRequest, Verdict, VerdictRequest,
)
from common.transport import ROUTER_ENV, Latest, RemoteError, open_router, open_session, request, wait_alive
from zgrasp.stack import free_loopback_endpoint

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def sim_service():
    endpoint = free_loopback_endpoint()
    router = open_router(endpoint)
    robot = f"simtest{os.getpid()}"
    env = dict(os.environ, **{ROUTER_ENV: endpoint, "PYTHONPATH": str(REPO)})
    proc = subprocess.Popen([sys.executable, "-m", "services.sim.service", "--robot", robot, "--log-level", "WARNING"],
                            cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    session = open_session(endpoint)
    keys = Keys(robot)
    try:
        missing = wait_alive(session, [keys.alive("sim")], timeout_s=120)
        if missing:
            proc.kill()
            pytest.fail(f"sim service never came alive: {proc.communicate(timeout=10)[0][-2000:]}")
        yield session, keys, proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
        session.close()
        router.close()


def test_depth_and_state_queries(sim_service):
    session, keys, proc = sim_service
    info = request(session, keys.sim("reset"), SceneReset(object="box", seed=2), SceneInfo, timeout_s=60)
    assert info.object == "box" and info.seed == 2
    frame = request(session, keys.sim("depth"), FrameRequest(), DepthFrame, timeout_s=30)
    assert frame.depth.shape == (480, 640) and frame.depth.dtype == np.float32 and frame.fx > 0
    js = request(session, keys.sim("arm/state"), StateRequest(), JointState)
    assert len(js.positions) == 6 and js.stamp >= info.sim_time_s
    gs = request(session, keys.sim("gripper/state"), StateRequest(), GripperState)
    assert gs.width_m == pytest.approx(0.085, abs=1e-3)
    gt = request(session, keys.sim("ground_truth"), GroundTruthRequest(), GroundTruth)
    np.testing.assert_allclose(np.asarray(gt.T_world_object), np.asarray(info.T_world_object), atol=1e-6)


def test_execute_publishes_joint_states(sim_service):
    session, keys, proc = sim_service
    latest = Latest(session, keys.sim("joint_states"), JointState)
    grip = Latest(session, keys.sim("gripper/state"), GripperState)
    time.sleep(0.5)  # let the subscriptions reach the router
    q0 = request(session, keys.sim("arm/state"), StateRequest(), JointState).positions
    traj = JointTrajectory(times=np.array([0.0, 1.0]), positions=np.vstack([q0, q0 + [0.2, 0.0, 0.0, 0.0, 0.0, 0.3]]))
    res = request(session, keys.sim("arm/execute"), traj, ExecutionResult, timeout_s=60)
    assert res.ok, res.reason
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        last = latest.value
        if last is not None and np.allclose(last.positions, res.final_positions, atol=1e-9):
            break
        time.sleep(0.05)
    assert latest.count >= 10  # during the move, at the publish rate, and after it
    now = request(session, keys.sim("arm/state"), StateRequest(), JointState)
    np.testing.assert_allclose(latest.value.positions, now.positions, atol=1e-9)
    s = request(session, keys.sim("gripper/drive"), GripperDrive(width_m=0.0, force_n=20.0), GripperState, timeout_s=30)
    assert s.width_m < 0.002 and not s.object_detected
    time.sleep(0.3)
    assert grip.value is not None and grip.value.width_m == pytest.approx(s.width_m, abs=1e-4)


def test_bad_requests_get_error_replies_and_the_service_survives(sim_service):
    session, keys, proc = sim_service
    with pytest.raises(RemoteError) as e:
        request(session, keys.sim("depth"), StateRequest(), DepthFrame)  # wrong message type
    assert e.value.code == "bad_request"
    replies = list(session.get(keys.sim("depth"), payload=b"junk", attachment=b"{not json", timeout=10))
    assert replies and replies[0].ok is None  # an error reply, not silence
    with pytest.raises(RemoteError) as e:
        request(session, keys.sim("reset"), SceneReset(object="teapot"), SceneInfo)
    assert e.value.code == "unknown_object" and "teapot" in e.value.message
    bad = JointTrajectory(times=np.array([0.0, 1.0]), positions=np.zeros((2, 5)))
    with pytest.raises(RemoteError) as e:
        request(session, keys.sim("arm/execute"), bad, ExecutionResult)
    assert e.value.code == "bad_trajectory"
    nan = JointTrajectory(times=np.array([0.0, 1.0]), positions=np.full((2, 6), np.nan))
    with pytest.raises(RemoteError) as e:
        request(session, keys.sim("arm/execute"), nan, ExecutionResult)
    assert e.value.code == "bad_trajectory"
    with pytest.raises(RemoteError) as e:
        request(session, keys.sim("gripper/drive"), GripperDrive(width_m=0.5, force_n=10.0), GripperState)
    assert e.value.code == "bad_gripper_command"
    # still serving
    assert proc.poll() is None
    frame = request(session, keys.sim("depth"), FrameRequest(), DepthFrame, timeout_s=30)
    assert frame.depth.shape == (480, 640)
    v = request(session, keys.sim("verdict"), VerdictRequest(hold_s=0.2), Verdict, timeout_s=30)
    assert not v.held
