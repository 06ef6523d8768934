"""The camera service over real Zenoh: the replay backend (recorded .npz clouds, no sim) in camera
processes of its own, bad frames, and the sim backend in the shared stack."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from tests.common.inbox import Inbox, wait_matching
from zgrasp.common.geometry import invert_transform
from zgrasp.common.keys import Keys
from zgrasp.common.messages import (
    DepthFrame,
    FrameRequest,
    GroundTruth,
    GroundTruthRequest,
    JointState,
    PointCloud,
    SceneInfo,
    SceneReset,
)
from zgrasp.common.robot_model import load_robot_model
from zgrasp.common.transport import (
    RemoteError,
    open_router,
    open_session,
    publisher,
    request,
    wait_alive,
)
from zgrasp.services.sim.params import SimParams
from zgrasp.stack import free_loopback_endpoint, service_command

READY_S = 60.0      # bounds on event waits (a loaded machine), never timing assertions
H, W = 24, 32
ROBOT = load_robot_model()
Q = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.2])


def start_camera(session, robot: str, router: str, *sets: str) -> subprocess.Popen:
    flags = [a for s in sets for a in ("--set", s)]
    proc = subprocess.Popen([*service_command("camera", robot, router), *flags], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    if wait_alive(session, [Keys(robot).alive("camera")], READY_S):
        proc.kill()
        pytest.fail(f"the camera never came up: {proc.communicate(timeout=10)[0][-2000:]}")
    return proc


def stop(proc: subprocess.Popen) -> None:
    proc.terminate()
    try:
        out = proc.communicate(timeout=20)[0]
    except subprocess.TimeoutExpired:
        proc.kill()
        out = proc.communicate()[0]
    sys.stdout.write(out[-4000:])


def send_joint_states(session, keys: Keys) -> None:
    joints = publisher(session, keys.arm_joint_states)
    assert wait_matching(joints.publisher, READY_S), "the camera does not listen to the joint states"
    joints(JointState(names=list(ROBOT.joint_names), positions=Q, velocities=np.zeros(6), stamp=1.0))


def capture(session, keys: Keys) -> PointCloud:
    return request(session, keys.camera_capture, FrameRequest(), PointCloud, timeout_s=READY_S)


@pytest.fixture(scope="module")
def router():
    endpoint = free_loopback_endpoint()
    r = open_router(endpoint)
    session = open_session(endpoint)
    yield endpoint, session
    session.close()
    r.close()


@pytest.fixture(scope="module")
def good_clouds() -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    clouds = [rng.uniform(0.3, 1.0, (H, W, 3)).astype(np.float32) for _ in range(2)]
    clouds[1][0, :3] = np.nan                                          # no return: NaN stays NaN
    return clouds


@pytest.fixture(scope="module")
def replay(router, good_clouds, tmp_path_factory):
    """A replay camera on a folder of two recorded clouds, a subscription to what it publishes."""
    endpoint, session = router
    folder = tmp_path_factory.mktemp("replay")
    np.savez(folder / "a_first.npz", points=good_clouds[0])
    np.savez(folder / "b_second.npz", points=good_clouds[1].astype(np.float64))   # played as float32
    keys = Keys(f"camreplay{os.getpid()}")
    proc = start_camera(session, keys.robot, endpoint, "backend=replay", f"backends.replay.path={folder}")
    clouds = Inbox(session, keys.camera_cloud, PointCloud)
    try:
        send_joint_states(session, keys)
        clouds.wait_until_live(lambda: capture(session, keys), READY_S, retry_s=2.0)
        yield session, keys, proc, clouds
    finally:
        clouds.close()
        stop(proc)


def test_replay_plays_the_folder_in_name_order_looping(replay, good_clouds):
    session, keys, proc, clouds = replay
    headers = [capture(session, keys) for _ in range(3)]
    assert [h.seq for h in headers] == [headers[0].seq + k for k in range(3)]
    played = []
    for h in headers:
        cloud = clouds.wait_for(lambda c, seq=h.seq: c.seq == seq, READY_S)
        assert cloud is not None, f"cloud {h.seq} not published"
        assert cloud.points.dtype == np.float32
        matches = [k for k, g in enumerate(good_clouds) if np.array_equal(cloud.points, g, equal_nan=True)]
        assert len(matches) == 1, f"cloud {h.seq} is none of the folder's files"
        played.append(matches[0])
        assert (cloud.stamp, cloud.T_world_sensor) == (h.stamp, h.T_world_sensor)
    # every capture plays the next file, looping (seqs count from the camera's start time, not from 1)
    assert played == [(played[0] + k) % 2 for k in range(3)]
    assert proc.poll() is None


def test_replay_cloud_is_stamped_with_the_sensor_pose_of_the_joint_states(replay):
    session, keys, _, _ = replay
    header = capture(session, keys)
    assert header.points.shape == (0, 3)                              # the reply is the header only
    np.testing.assert_allclose(np.asarray(header.T_world_sensor), ROBOT.sensor_pose(Q), atol=1e-9)


def test_bad_frames_get_error_replies_and_the_camera_keeps_serving(router, good_clouds, tmp_path):
    endpoint, session = router
    np.savez(tmp_path / "a_good.npz", points=good_clouds[0])
    np.savez(tmp_path / "b_bad_shape.npz", points=np.zeros((H, W, 4), np.float32))
    np.savez(tmp_path / "c_no_points.npz", depth=np.zeros((H, W), np.float32))
    keys = Keys(f"cambad{os.getpid()}")
    started_ms = time.time_ns() // 1_000_000
    proc = start_camera(session, keys.robot, endpoint, "backend=replay", f"backends.replay.path={tmp_path}",
                        "joint_state_timeout_s=0.5")
    try:
        with pytest.raises(RemoteError) as no_joints:                  # nothing to stamp T_world_sensor with
            capture(session, keys)
        send_joint_states(session, keys)
        with pytest.raises(RemoteError) as bad_shape:
            capture(session, keys)
        with pytest.raises(RemoteError) as no_points:
            capture(session, keys)
        good = capture(session, keys)                                  # the folder loops back to the good file
        assert proc.poll() is None
    finally:
        stop(proc)
    assert no_joints.value.code == "no_joint_states"
    assert "end in shape" in bad_shape.value.message and "(3,)" in bad_shape.value.message
    assert "points" in no_points.value.message
    # the fourth capture: seqs count from the camera's start time (ms), on across restarts
    assert started_ms + 3 <= good.seq <= time.time_ns() // 1_000_000 + 3
    assert np.allclose(good.T_world_sensor, ROBOT.sensor_pose(Q))


def test_replay_without_clouds_refuses_to_start(router, tmp_path):
    endpoint, _ = router
    proc = subprocess.run([*service_command("camera", "camnone", endpoint), "--set", "backend=replay",
                           "--set", f"backends.replay.path={tmp_path / 'missing'}"], capture_output=True, text=True,
                          timeout=READY_S, check=False)
    assert proc.returncode != 0 and "no recording at" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr               # one clear line


# --------------------------------------------------------------------------- sim backend (shared stack)

def test_sim_cloud_back_projects_the_depth_frame_and_carries_the_true_sensor_pose(client, stack):
    keys = Keys(stack.robot)
    request(client, keys.sim("reset"), SceneReset(object="box", seed=0), SceneInfo, timeout_s=120.0)
    clouds = Inbox(client, keys.camera_cloud, PointCloud)
    headers: list[PointCloud] = []
    try:
        clouds.wait_until_live(lambda: headers.append(capture(client, keys)), 120.0, retry_s=5.0)
        cloud = clouds.wait_for(lambda c: c.seq == headers[-1].seq, READY_S)
    finally:
        clouds.close()
    assert cloud is not None and cloud.points.shape == (480, 640, 3) and cloud.points.dtype == np.float32
    # every return lies on its own pixel's ray (pinhole model, the sim's intrinsics) within the range
    frame = request(client, keys.sim("depth"), FrameRequest(), DepthFrame, timeout_s=READY_S)
    pts = cloud.points
    finite = np.isfinite(pts).all(axis=-1)
    assert finite.mean() > 0.5
    v, u = np.nonzero(finite)
    x, y, z = pts[finite].astype(np.float64).T
    np.testing.assert_allclose(frame.fx * x / z + frame.cx, u, atol=1e-3)
    np.testing.assert_allclose(frame.fy * y / z + frame.cy, v, atol=1e-3)
    sim = SimParams()
    assert z.min() >= sim.camera_near_m and z.max() <= sim.camera_far_m
    # T_world_sensor from the joint states equals the simulator's true TCP pose through the hand-eye transform
    truth = request(client, keys.sim("ground_truth"), GroundTruthRequest(), GroundTruth, timeout_s=READY_S)
    T_true = np.asarray(truth.T_world_tcp) @ invert_transform(ROBOT.T_flange_tcp) @ ROBOT.T_flange_sensor
    T = np.asarray(cloud.T_world_sensor)
    assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) < 1e-3
    assert np.linalg.norm(T[:3, :3] - T_true[:3, :3]) < 2e-3


def test_a_cloud_captured_right_after_a_move_carries_the_pose_it_was_taken_from(client, stack):
    """The executive captures as soon as its move returns; the move's last joint state reaches the
    camera by another path (sim -> arm relay -> camera) and may arrive after the capture request.
    The cloud must be stamped from the joint state of the frame's moment, not an older one."""
    from zgrasp.common.messages import MoveRequest, MoveResult

    keys = Keys(stack.robot)
    request(client, keys.sim("reset"), SceneReset(object="box", seed=0), SceneInfo, timeout_s=120.0)
    home = request(client, keys.sim("ground_truth"), GroundTruthRequest(), GroundTruth, timeout_s=READY_S)
    T_home = np.asarray(home.T_world_tcp)
    errors = []
    for k in range(6):
        target = T_home.copy()
        target[:3, 3] += (0.0, 0.06 if k % 2 == 0 else 0.0, -0.03 if k % 2 == 0 else 0.0)
        moved = request(client, keys.arm_move, MoveRequest(target=target.tolist()), MoveResult, timeout_s=READY_S)
        assert moved.ok, moved.reason
        cloud = capture(client, keys)
        truth = request(client, keys.sim("ground_truth"), GroundTruthRequest(), GroundTruth, timeout_s=READY_S)
        T_true = np.asarray(truth.T_world_tcp) @ invert_transform(ROBOT.T_flange_tcp) @ ROBOT.T_flange_sensor
        errors.append(float(np.linalg.norm(np.asarray(cloud.T_world_sensor)[:3, 3] - T_true[:3, 3])))
    assert max(errors) < 1e-3, [f"{e * 1000:.1f} mm" for e in errors]
