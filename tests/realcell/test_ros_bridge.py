"""The ROS 2 bridge as a real process beside a real planner: a client that knows only ROS 2 message
definitions (rosbags' typestore) and Zenoh publishes a PointCloud2 and a static TF, and decodes
the bridge's PoseStamped and Float64 — the same grasp the planner gives for that cloud directly."""

import os
import subprocess
import sys
import threading

import numpy as np
import pytest
import zenoh
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from tests.realcell.conftest import REPO
from tests.realcell.scenes import box_view
from zgrasp.common.keys import Keys
from zgrasp.common.messages import GraspPlan
from zgrasp.common.messages.sensing import PointCloud
from zgrasp.common.transport import ROUTER_ENV, open_session, request, session_config, wait_alive

TS = get_typestore(Stores.ROS2_HUMBLE)
T_ = TS.types
STAMP = (1234, 500_000_000)


def header(frame):
    return T_["std_msgs/msg/Header"](stamp=T_["builtin_interfaces/msg/Time"](sec=STAMP[0], nanosec=STAMP[1]), frame_id=frame)


def cloud_cdr(points):
    fields = [T_["sensor_msgs/msg/PointField"](name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyz")]
    h, w = points.shape[:2]
    msg = T_["sensor_msgs/msg/PointCloud2"](header=header("cam_optical"), height=h, width=w, fields=fields,
                                            is_bigendian=False, point_step=12, row_step=12 * w,
                                            data=points.reshape(-1).view(np.uint8), is_dense=False)
    return bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2"))


def tf_cdr(T):
    x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
    tr = T_["geometry_msgs/msg/Transform"](
        translation=T_["geometry_msgs/msg/Vector3"](x=T[0, 3], y=T[1, 3], z=T[2, 3]),
        rotation=T_["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w))
    ts = T_["geometry_msgs/msg/TransformStamped"](header=header("world"), child_frame_id="cam_optical", transform=tr)
    return bytes(TS.serialize_cdr(T_["tf2_msgs/msg/TFMessage"](transforms=[ts]), "tf2_msgs/msg/TFMessage"))


KEYS = {
    "ros2dds": {"pose": "zgrasp/grasp_pose", "width": "zgrasp/grasp_width", "cloud": "camera/depth/points",
                "tf_static": "tf_static"},
    "rmw_zenoh": {"pose": "0/zgrasp/grasp_pose/geometry_msgs::msg::dds_::PoseStamped_/TypeHashNotSupported",
                  "width": "0/zgrasp/grasp_width/std_msgs::msg::dds_::Float64_/TypeHashNotSupported",
                  "cloud": "0/camera/depth/points/sensor_msgs::msg::dds_::PointCloud2_/TypeHashNotSupported",
                  "tf_static": "0/tf_static/tf2_msgs::msg::dds_::TFMessage_/TypeHashNotSupported"},
}


@pytest.fixture(scope="module")
def planner_and_bridge(router):
    robot = f"rosbr{os.getpid()}"
    env = dict(os.environ, **{ROUTER_ENV: router, "PYTHONPATH": str(REPO)})
    procs = {}
    client = open_session(router)
    try:
        procs["planner"] = subprocess.Popen([sys.executable, "-m", "zgrasp.cli", "serve", "planner", "--robot", robot],
                                            cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for style in KEYS:
            procs[style] = subprocess.Popen(
                [sys.executable, "-m", "zgrasp.services.ros_bridge.service", "--robot", robot, "--set", f"key_style={style}"],
                cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        keys = Keys(robot)
        missing = wait_alive(client, [keys.alive("planner"), keys.alive("ros_bridge")], timeout_s=120)
        assert not missing, missing
        yield client, keys
    finally:
        for p in procs.values():
            p.terminate()
        for name, p in procs.items():
            print(name, p.communicate(timeout=20)[0][-3000:])
        client.close()


@pytest.mark.parametrize("style", list(KEYS))
def test_a_ros2_only_client_decodes_the_bridges_grasp(router, planner_and_bridge, style):
    client, keys = planner_and_bridge
    points, T_world_sensor = box_view()
    direct = request(client, keys.planner_plan, PointCloud(points=points, T_world_sensor=T_world_sensor.tolist()),
                     GraspPlan, timeout_s=60)
    ros = zenoh.open(session_config("client", connect=[router]))  # a plain Zenoh session: no zgrasp codec
    got, attachments, arrived = {}, [], threading.Event()

    def keep(name):
        def handler(sample):
            got[name] = sample.payload.to_bytes()
            if sample.attachment is not None:
                attachments.append(sample.attachment.to_bytes())
            if {"pose", "width"} <= set(got):
                arrived.set()
        return handler

    subs = [ros.declare_subscriber(KEYS[style][n], keep(n)) for n in ("pose", "width")]
    try:
        for _ in range(6):  # the bridge plans the newest cloud; publish again if the first was missed
            # tf_static is latched in ROS 2 (a late subscriber still gets it); a fresh Zenoh session's
            # first put can go before it has learnt of the bridge's subscriber, so it is sent again too
            ros.put(KEYS[style]["tf_static"], tf_cdr(T_world_sensor))
            ros.put(KEYS[style]["cloud"], cloud_cdr(points))
            if arrived.wait(10.0):
                break
        assert arrived.is_set(), "no grasp on the bridge's topics"
    finally:
        for s in subs:
            s.undeclare()
        ros.close()
    pose = TS.deserialize_cdr(got["pose"], "geometry_msgs/msg/PoseStamped")
    width = TS.deserialize_cdr(got["width"], "std_msgs/msg/Float64")
    assert pose.header.frame_id == "world"
    assert (pose.header.stamp.sec, pose.header.stamp.nanosec) == STAMP
    T = np.asarray(direct.T_world_tcp)
    p, q = pose.pose.position, pose.pose.orientation
    np.testing.assert_allclose([p.x, p.y, p.z], T[:3, 3], atol=1e-6)
    np.testing.assert_allclose(Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix(), T[:3, :3], atol=1e-6)
    assert width.data == pytest.approx(direct.width, abs=1e-9)
    if style == "rmw_zenoh":  # sequence number, source timestamp, then the 16-byte GID with its length
        assert attachments and all(len(a) == 8 + 8 + 1 + 16 and a[16] == 16 for a in attachments)
