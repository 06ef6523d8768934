"""``grasp record`` on a real sim stack (sim, arm, camera, planner processes): the MCAP read back by
rosbags' own reader has the ROS 2 types, frames and stamps of what the camera published, and
played through the ``replay`` camera (a camera service with no arm and no sim) it gives the same
clouds bit for bit, the same poses, and the same plans."""

import os
import sys
import threading

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from tests.realcell.conftest import capture, look_at_an_object, run_grasp, service_process
from zgrasp.common.keys import Keys
from zgrasp.common.messages import GraspPlan, NextView, NoGrasp
from zgrasp.common.messages.sensing import PointCloud
from zgrasp.common.robot_model import load_robot_model
from zgrasp.common.transport import open_session, request, subscribe, wait_alive
from zgrasp.stack import Stack, free_loopback_endpoint

N_CLOUDS = 2
PLAN_REPLIES = (GraspPlan, NextView, NoGrasp)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The stack, the clouds it published (the oracle, received by the test itself), and the MCAP."""
    out = tmp_path_factory.mktemp("rec") / "episode.mcap"
    stack = Stack(robot=f"rec{os.getpid()}", router=free_loopback_endpoint(), services=("sim", "arm", "camera", "planner"),
                  log=sys.stdout)
    stack.start(ready_timeout_s=300.0)
    client = open_session(stack.router)
    seen, lock = [], threading.Lock()

    def keep(cloud):
        with lock:
            seen.append(cloud)

    keys = Keys(stack.robot)
    sub = subscribe(client, keys.camera_cloud, PointCloud, keep)
    try:
        look_at_an_object(client, keys)
        rec = run_grasp(["record", str(out), "--robot", stack.robot, "--router", stack.router,
                         "--capture", str(N_CLOUDS)], stack.router, timeout_s=300)
        assert rec.returncode == 0, rec.stderr
        sub.undeclare()
        with lock:
            clouds = sorted(seen, key=lambda c: c.seq)
        assert len(clouds) == N_CLOUDS
        yield stack, client, clouds, out
    finally:
        client.close()
        stack.stop()


def test_the_mcap_has_ros2_types_frames_and_stamps(recorded):
    _, _, clouds, path = recorded
    with AnyReader([path]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == {"/camera/depth/points": "sensor_msgs/msg/PointCloud2",
                         "/camera/depth/camera_info": "sensor_msgs/msg/CameraInfo",
                         "/tf": "tf2_msgs/msg/TFMessage", "/joint_states": "sensor_msgs/msg/JointState",
                         "/zgrasp/camera/T_world_sensor": "std_msgs/msg/Float64MultiArray"}
        by_topic = {}
        for conn, t_ns, raw in reader.messages():
            by_topic.setdefault(conn.topic, []).append((t_ns, reader.deserialize(raw, conn.msgtype)))
    pcs, tfs, infos = by_topic["/camera/depth/points"], by_topic["/tf"], by_topic["/camera/depth/camera_info"]
    assert len(pcs) == len(tfs) == len(infos) == N_CLOUDS
    for cloud, (t_ns, pc), (_, tf), (_, info) in zip(clouds, pcs, tfs, infos, strict=True):
        h, w, _ = cloud.points.shape
        assert (pc.header.frame_id, pc.height, pc.width, pc.point_step) == ("sensor_optical", h, w, 12)
        assert np.frombuffer(pc.data.tobytes(), "<f4").tobytes() == cloud.points.tobytes()
        assert abs(pc.header.stamp.sec + pc.header.stamp.nanosec * 1e-9 - cloud.stamp) < 1e-9
        assert abs(t_ns * 1e-9 - cloud.stamp) < 1e-9
        edge = tf.transforms[0]
        assert (edge.header.frame_id, edge.child_frame_id) == ("world", "sensor_optical")
        np.testing.assert_allclose([edge.transform.translation.x, edge.transform.translation.y,
                                    edge.transform.translation.z], np.asarray(cloud.T_world_sensor)[:3, 3])
        K = cloud.intrinsics
        np.testing.assert_allclose(info.k, [K.fx, 0, K.cx, 0, K.fy, K.cy, 0, 0, 1])
        assert (info.width, info.height) == (w, h)
    joints = by_topic["/joint_states"]
    assert joints and list(joints[-1][1].name) == load_robot_model().joint_names


def test_replaying_the_mcap_gives_the_same_clouds_poses_and_plans(recorded):
    stack, client, clouds, path = recorded
    robot = f"play{os.getpid()}"
    with service_process("camera", robot, stack.router, ["--set", "backend=replay",
                                                         "--set", f"backends.replay.path={path}"]):
        assert not wait_alive(client, [Keys(robot).alive("camera")], timeout_s=120)
        got = capture(client, Keys(robot), N_CLOUDS)
    keys = Keys(stack.robot)
    for original, played in zip(clouds, got, strict=True):
        assert played.points.tobytes() == original.points.tobytes()
        assert abs(played.stamp - original.stamp) < 1e-9
        assert played.T_world_sensor == original.T_world_sensor  # exact: not through TF's quaternion
        assert played.intrinsics == original.intrinsics
        assert played.sensor_model == "ros2 /camera/depth/points"
        a = request(client, keys.planner_plan, original, PLAN_REPLIES, timeout_s=60)
        b = request(client, keys.planner_plan, played.model_copy(update={"seq": original.seq}), PLAN_REPLIES, timeout_s=60)
        assert type(a) is type(b)
        assert isinstance(a, GraspPlan | NextView), a  # a plan of the bottle, not of an empty table
        assert abs(b.cloud_stamp - a.cloud_stamp) < 1e-9
        same = {"timing_ms", "cloud_stamp"}
        assert b.model_dump(exclude=same | {"obstacles"}) == a.model_dump(exclude=same | {"obstacles"})
        assert b.obstacles.tobytes() == a.obstacles.tobytes()      # bit-identical plans and obstacles
