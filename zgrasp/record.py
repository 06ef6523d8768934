"""``grasp record OUT.mcap``: what the camera and the arm publish, written as ROS 2 messages to MCAP.

Topics (names are flags): ``sensor_msgs/PointCloud2`` (each ``camera/cloud``, organised, in its
optical frame), ``sensor_msgs/CameraInfo`` (when the cloud carries intrinsics),
``tf2_msgs/TFMessage`` (world -> the cloud's frame, the cloud's ``T_world_sensor`` at its stamp)
and ``sensor_msgs/JointState`` (``arm/joint_states``), and each cloud's ``T_world_sensor`` exactly
(``std_msgs/Float64MultiArray``, 16 row-major values, stamped by its position in the file next to
the cloud) so that a replay plans bit for bit what was planned live. Messages are CDR-encoded with the ROS 2
Humble definitions, which the file carries as ``ros2msg`` schemas: ``ros2 bag info``, Foxglove,
rosbags and the ``replay`` camera read it.

``--capture N`` asks the camera for N frames itself; otherwise it records what others trigger
until ``--clouds``, ``--duration-s`` or Ctrl-C.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path

from mcap.writer import CompressionType, Writer

from zgrasp.common.keys import DEFAULT_ROBOT, Keys
from zgrasp.common.messages import FrameRequest, JointState
from zgrasp.common.messages.sensing import PointCloud
from zgrasp.common.transport import RemoteError, open_session, request, subscribe
from zgrasp.services.ros_bridge import ros2


class McapRos2Writer:
    """A ROS 2 MCAP file: one channel per topic, schemas from the typestore; thread-safe writes."""

    def __init__(self, path: Path):
        self._writer = Writer(str(path), compression=CompressionType.ZSTD)  # the writer owns the file
        self._writer.start(profile="ros2", library="zgrasp record")
        self._channels: dict[str, int] = {}
        self._lock = threading.Lock()
        self.counts: dict[str, int] = {}

    def write(self, topic: str, typename: str, msg, stamp_s: float) -> None:
        data = ros2.serialize(msg, typename)
        with self._lock:
            if topic not in self._channels:
                schema = self._writer.register_schema(typename, "ros2msg", ros2.msgdef(typename).encode())
                self._channels[topic] = self._writer.register_channel(topic, "cdr", schema)
            ns = ros2.stamp_ns(stamp_s)
            self._writer.add_message(self._channels[topic], log_time=ns, data=data, publish_time=ns,
                                     sequence=self.counts.get(topic, 0))
            self.counts[topic] = self.counts.get(topic, 0) + 1

    def close(self) -> None:
        with self._lock:
            self._writer.finish()


class Recorder:
    """Subscribes to a robot's clouds and joint states and writes them through a McapRos2Writer."""

    def __init__(self, session, keys: Keys, out: McapRos2Writer, args: argparse.Namespace):
        self.out, self.args = out, args
        self.clouds = 0
        self.joint_states = 0
        self._cond = threading.Condition()
        self._subs = [subscribe(session, keys.camera_cloud, PointCloud, self.on_cloud),
                      subscribe(session, keys.arm_joint_states, JointState, self.on_joints)]

    def on_cloud(self, c: PointCloud) -> None:
        a, frame = self.args, c.frame_id
        self.out.write(a.tf_topic, ros2.TF_MESSAGE,
                       ros2.tf_message([ros2.transform_stamped(c.T_world_sensor, c.stamp, a.world_frame, frame)]), c.stamp)
        self.out.write(a.pose_topic, ros2.FLOAT64_ARRAY, ros2.float64_array(c.T_world_sensor), c.stamp)
        if c.intrinsics is not None:
            self.out.write(a.camera_info_topic, ros2.CAMERA_INFO, ros2.camera_info(c.intrinsics, c.stamp, frame), c.stamp)
        self.out.write(a.cloud_topic, ros2.POINTCLOUD2, ros2.pointcloud2(c.points, c.stamp, frame), c.stamp)
        with self._cond:
            self.clouds += 1
            self._cond.notify_all()

    def on_joints(self, js: JointState) -> None:
        self.out.write(self.args.joint_states_topic, ros2.JOINT_STATE,
                       ros2.joint_state(js.names, js.positions, js.velocities, js.stamp), js.stamp)
        with self._cond:
            self.joint_states += 1
            self._cond.notify_all()

    def wait_joint_state(self, timeout_s: float) -> bool:
        """Wait for a joint state newer than the last one recorded (none from a camera without an arm)."""
        with self._cond:
            seen = self.joint_states
            return self._cond.wait_for(lambda: self.joint_states > seen, timeout=timeout_s)

    def wait_clouds(self, n: int, timeout_s: float) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: self.clouds >= n, timeout=timeout_s)

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="grasp record", description=__doc__.split("\n\n")[0])
    p.add_argument("out", type=Path, help="the .mcap file to write")
    p.add_argument("--robot", default=DEFAULT_ROBOT)
    p.add_argument("--router", default=None, help="Zenoh router endpoint (default $ZGRASP_ROUTER or tcp/127.0.0.1:7447)")
    p.add_argument("--capture", type=int, default=0, metavar="N", help="ask the camera for N frames, then stop")
    p.add_argument("--clouds", type=int, default=0, metavar="N", help="stop after N clouds")
    p.add_argument("--duration-s", type=float, default=0.0, help="stop after this long (0: Ctrl-C)")
    p.add_argument("--timeout-s", type=float, default=60.0, help="longest wait for one capture")
    p.add_argument("--joint-state-wait-s", type=float, default=2.0,
                   help="with --capture: wait this long for the arm's joint state before each capture")
    p.add_argument("--cloud-topic", default="/camera/depth/points")
    p.add_argument("--camera-info-topic", default="/camera/depth/camera_info")
    p.add_argument("--joint-states-topic", default="/joint_states")
    p.add_argument("--tf-topic", default="/tf")
    p.add_argument("--pose-topic", default="/zgrasp/camera/T_world_sensor",
                   help="each cloud's T_world_sensor as 16 float64 (row-major): the exact pose, TF's quaternion is not")
    p.add_argument("--world-frame", default="world")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.out.suffix != ".mcap":
        print(f"grasp record: the output must be an .mcap file, got {args.out}", file=sys.stderr)
        return 2
    keys = Keys(args.robot)
    try:
        session = open_session(args.router, wait_for_router=False)
    except RemoteError as e:
        print(f"grasp record: {e.message}", file=sys.stderr)
        return 1
    out = McapRos2Writer(args.out)
    rec = Recorder(session, keys, out, args)
    try:
        return _record(session, keys, rec, args)
    finally:
        rec.close()
        session.close()
        out.close()
        print(f"grasp record: {args.out}: " + ", ".join(f"{t} {n}" for t, n in sorted(out.counts.items())))


def _record(session, keys: Keys, rec: Recorder, args: argparse.Namespace) -> int:
    for k in range(args.capture):
        if not rec.wait_joint_state(args.joint_state_wait_s):
            print(f"grasp record: no joint states on {keys.arm_joint_states}: recording the camera alone", file=sys.stderr)
        try:
            request(session, keys.camera_capture, FrameRequest(), PointCloud, timeout_s=args.timeout_s)
        except RemoteError as e:
            print(f"grasp record: capture {k + 1} of {args.capture}: {e}", file=sys.stderr)
            return 1
        if not rec.wait_clouds(k + 1, args.timeout_s):
            print(f"grasp record: cloud {k + 1} never arrived on {keys.camera_cloud}", file=sys.stderr)
            return 1
    if args.capture:
        return 0
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    deadline = time.monotonic() + args.duration_s if args.duration_s else None
    while not stop.is_set():
        if args.clouds and rec.wait_clouds(args.clouds, 0.1):
            break
        if deadline is not None and time.monotonic() > deadline:
            break
        stop.wait(0.1)
    return 0
