"""ROS 2 bridge: zgrasp as ROS 2 topics, CDR on the Zenoh keys a ROS 2 graph uses, without ROS.

In: ``sensor_msgs/PointCloud2`` on ``cloud_topic`` (posed by the TF on ``tf_topic`` /
``tf_static_topic`` from ``world_frame`` to the cloud's frame); each cloud is sent to the planner.
Out: the plan as ``geometry_msgs/PoseStamped`` (TCP frame: z approach, y closing) with the object
width and finger opening as ``std_msgs/Float64``, or the next view's sensor pose.

Run: ``grasp serve ros_bridge --robot sim0 [--set key_style=rmw_zenoh]``.
"""

from __future__ import annotations

import logging
import os
import sys
import threading
import time

import numpy as np
import zenoh

from zgrasp.common.messages import GraspPlan, NextView, NoGrasp
from zgrasp.common.messages.sensing import PointCloud
from zgrasp.common.service_runtime import ServiceRuntime, run_service
from zgrasp.common.transport import RemoteError, request
from zgrasp.services.ros_bridge import ros2
from zgrasp.services.ros_bridge.keys import rmw_zenoh_attachment, topic_key
from zgrasp.services.ros_bridge.params import RosBridgeParams

log = logging.getLogger("zgrasp.ros_bridge")
_NO_HASH = "TypeHashNotSupported"


class RosTopics:
    """Publishers and subscribers of ROS 2 topics on one Zenoh session, in one key style."""

    def __init__(self, session: zenoh.Session, params: RosBridgeParams):
        self.session, self.p = session, params
        self._gid = os.urandom(16)
        self._seq = 0
        self._pubs: dict[str, zenoh.Publisher] = {}
        self._subs: list[zenoh.Subscriber] = []

    def key(self, topic: str, typename: str) -> str:
        p = self.p
        return topic_key(topic, typename, p.key_style, p.domain_id, p.namespace, p.type_hashes.get(typename, _NO_HASH))

    def publish(self, topic: str, typename: str, msg) -> None:
        key = self.key(topic, typename)
        if key not in self._pubs:
            self._pubs[key] = self.session.declare_publisher(key)
        self._seq += 1
        attachment = rmw_zenoh_attachment(self._seq, time.time_ns(), self._gid) if self.p.key_style == "rmw_zenoh" else None
        self._pubs[key].put(ros2.serialize(msg, typename), attachment=attachment)

    def subscribe(self, topic: str, typename: str, on_message) -> None:
        def handler(sample: zenoh.Sample) -> None:
            try:
                msg = ros2.deserialize(sample.payload.to_bytes(), typename)
            except Exception as e:  # noqa: BLE001 - anything from the wire: drop it, keep serving
                log.warning("dropped a %s on %s that does not decode: %s", typename, topic, e)
                return
            on_message(msg)

        self._subs.append(self.session.declare_subscriber(self.key(topic, typename), handler))

    def close(self) -> None:
        for entity in [*self._subs, *self._pubs.values()]:
            entity.undeclare()


class RosBridge:
    """Plans every PointCloud2 that arrives (the newest one when clouds come faster than plans)."""

    def __init__(self, rt: ServiceRuntime, params: RosBridgeParams):
        self.rt, self.p = rt, params
        self.topics = RosTopics(rt.session, params)
        self.tf = ros2.TfBuffer()
        self._latest = None
        self._wake = threading.Condition()
        self._stop = False
        self.topics.subscribe(params.tf_topic, ros2.TF_MESSAGE, lambda m: self.tf.add(m))
        self.topics.subscribe(params.tf_static_topic, ros2.TF_MESSAGE, lambda m: self.tf.add(m, static=True))
        self.topics.subscribe(params.cloud_topic, ros2.POINTCLOUD2, self._on_cloud)
        self._worker = threading.Thread(target=self._run, name="ros-bridge-plan", daemon=True)
        self._worker.start()

    def _on_cloud(self, msg) -> None:
        with self._wake:
            self._latest = msg
            self._wake.notify()

    def _run(self) -> None:
        while True:
            with self._wake:
                self._wake.wait_for(lambda: self._latest is not None or self._stop)
                if self._stop:
                    return
                msg, self._latest = self._latest, None
            try:
                self.plan(msg)
            except (RemoteError, ValueError) as e:
                log.warning("cloud at %.3f s not planned: %s", ros2.seconds(msg.header.stamp), e)
            except Exception:  # noqa: BLE001  (one bad cloud must not end the planning thread)
                log.exception("cloud at %.3f s not planned", ros2.seconds(msg.header.stamp))

    def cloud(self, msg) -> PointCloud:
        """The zgrasp cloud of a PointCloud2, posed by TF; ValueError when TF does not reach it."""
        stamp, frame = ros2.seconds(msg.header.stamp), msg.header.frame_id
        T = np.eye(4) if frame == self.p.world_frame else self.tf.lookup(self.p.world_frame, frame, stamp)
        if T is None:
            raise ValueError(f"no TF from {self.p.world_frame!r} to {frame!r} at {stamp:.3f} s")
        return PointCloud(points=ros2.points_from_pointcloud2(msg), T_world_sensor=T.tolist(), stamp=stamp,
                          frame_id=frame or "sensor_optical", sensor_model=f"ros2 {self.p.cloud_topic}")

    def plan(self, msg) -> None:
        cloud = self.cloud(msg)
        reply = request(self.rt.session, self.rt.keys.planner_plan, cloud, (GraspPlan, NextView, NoGrasp),
                        timeout_s=self.p.plan_timeout_s)
        p, stamp = self.p, cloud.stamp
        if isinstance(reply, GraspPlan):
            pose = ros2.pose_stamped(reply.T_world_tcp, stamp, p.world_frame)
            self.topics.publish(p.grasp_pose_topic, ros2.POSE_STAMPED, pose)
            self.topics.publish(p.grasp_width_topic, ros2.FLOAT64, ros2.float64(reply.width))
            self.topics.publish(p.grasp_opening_topic, ros2.FLOAT64, ros2.float64(reply.opening))
        elif isinstance(reply, NextView):
            view = ros2.pose_stamped(reply.T_world_sensor, stamp, p.world_frame)
            self.topics.publish(p.next_view_topic, ros2.POSE_STAMPED, view)
        else:
            log.info("no grasp for the cloud at %.3f s: %s", stamp, reply.reason)

    def close(self) -> None:
        with self._wake:
            self._stop = True
            self._wake.notify()
        self._worker.join(timeout=5.0)
        self.topics.close()


def main(argv: list[str] | None = None) -> int:
    return run_service("ros_bridge", __doc__, RosBridgeParams, RosBridge, argv)


if __name__ == "__main__":
    sys.exit(main())
