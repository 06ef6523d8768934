"""The sim service as a real process behind a real router: answers, refuses bad input, keeps running."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.common.inbox import Inbox
from zgrasp.common.keys import Keys
from zgrasp.common.messages import (
    DepthFrame,
    ExecutionResult,
    FrameRequest,
    GripperDrive,
    GripperState,
    GroundTruth,
    GroundTruthRequest,
    JointState,
    JointTrajectory,
    SceneInfo,
    SceneReset,
    StateRequest,
    Verdict,
    VerdictRequest,
)
from zgrasp.common.transport import ROUTER_ENV, RemoteError, open_router, open_session, request, wait_alive
from zgrasp.services.sim.params import SimParams
from zgrasp.stack import free_loopback_endpoint

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def sim_service():
    endpoint = free_loopback_endpoint()
    router = open_router(endpoint)
    robot = f"simtest{os.getpid()}"
    env = dict(os.environ, **{ROUTER_ENV: endpoint, "PYTHONPATH": str(REPO)})
    # published at the sim-time rate, uncapped in wall time (the cap: test_physics.py)
    proc = subprocess.Popen([sys.executable, "-m", "zgrasp.services.sim.service", "--robot", robot, "--log-level", "WARNING",
                             "--set", "joint_state_publish_max_wall_hz=1e9"],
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
    joints = Inbox(session, keys.sim("joint_states"), JointState)
    grip = Inbox(session, keys.sim("gripper/state"), GripperState)
    try:
        # every command publishes the states when it is done: drive the gripper where it is until both arrive
        width = request(session, keys.sim("gripper/state"), StateRequest(), GripperState).width_m
        def stay():
            return request(session, keys.sim("gripper/drive"), GripperDrive(width_m=width, force_n=20.0),
                           GripperState, timeout_s=30)
        joints.wait_until_live(stay, timeout_s=30)
        grip.wait_until_live(stay, timeout_s=30)
        q0 = request(session, keys.sim("arm/state"), StateRequest(), JointState).positions
        t0 = request(session, keys.sim("arm/state"), StateRequest(), JointState).stamp
        duration_s = 1.0
        traj = JointTrajectory(times=np.array([0.0, duration_s]),
                               positions=np.vstack([q0, q0 + [0.2, 0.0, 0.0, 0.0, 0.0, 0.3]]))
        res = request(session, keys.sim("arm/execute"), traj, ExecutionResult, timeout_s=60)
        assert res.ok, res.reason
        final = joints.wait_for(lambda m: np.allclose(m.positions, res.final_positions, atol=1e-9), timeout_s=10)
        assert final is not None, "the final joint state was never published"
        now = request(session, keys.sim("arm/state"), StateRequest(), JointState)
        np.testing.assert_allclose(final.positions, now.positions, atol=1e-9)
        # during the move: at the publish rate of sim time (50 Hz), positions on the way from q0
        during = [m for m in joints.messages if t0 < m.stamp < t0 + duration_s]
        assert len(during) >= 0.8 * duration_s * SimParams().joint_state_publish_hz, len(during)
        assert len({round(float(m.positions[0]), 6) for m in during}) > len(during) // 2   # the arm was moving
        s = request(session, keys.sim("gripper/drive"), GripperDrive(width_m=0.0, force_n=20.0), GripperState, timeout_s=30)
        assert s.width_m < 0.002 and not s.object_detected
        published = grip.wait_for(lambda m: m.seq >= s.seq, timeout_s=10)
        assert published is not None and published.width_m == pytest.approx(s.width_m, abs=1e-4)
    finally:
        joints.close()
        grip.close()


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
