"""Camera service: capture a depth frame, turn it into a cloud, stamp it with T_world_sensor, publish.

``T_world_sensor`` comes from the arm's joint states through forward kinematics and the hand-eye
transform (``config/robot.toml``), never from the sim's ground truth.
"""

from __future__ import annotations

import itertools
import logging
import threading
import time

import numpy as np
import rerun as rr

from zgrasp.common.backends import exit_on_backend_error
from zgrasp.common.messages import FrameRequest, JointState
from zgrasp.common.messages.sensing import PointCloud
from zgrasp.common.robot_model import RobotModel, load_robot_model
from zgrasp.common.service_runtime import ServiceRuntime, run_service
from zgrasp.common.transport import Latest, RemoteError, publisher, serve
from zgrasp.services.camera.backends import CAMERA_BACKENDS, CameraBackend, CameraContext
from zgrasp.services.camera.params import CameraParams

log = logging.getLogger("zgrasp.camera")


class CameraService:
    def __init__(self, rt: ServiceRuntime, params: CameraParams, backend: CameraBackend, robot: RobotModel):
        self.rt, self.params, self.backend, self.robot = rt, params, backend, robot
        self._joints = Latest(rt.session, rt.keys.arm_joint_states, JointState)
        self._publish = publisher(rt.session, rt.keys.camera_cloud, bulky=True)
        # seqs go on increasing across restarts (they start at the start time, ms): the planner keeps the
        # last clouds by seq, and a restarted camera counting from 1 again would name an old cloud
        self._seq = itertools.count(time.time_ns() // 1_000_000)
        self._lock = threading.Lock()
        self._queryable = serve(rt.session, rt.keys.camera_capture, FrameRequest, self.capture, "camera")

    def close(self) -> None:
        self._queryable.undeclare()
        self.backend.close()

    def sensor_pose(self) -> np.ndarray:
        state = self._joints.value or self._joints.wait(self.params.joint_state_timeout_s)
        if state is None:
            raise RemoteError("no_joint_states", "no joint states from the arm: cannot stamp T_world_sensor")
        return self.robot.sensor_pose(state.positions)

    def capture(self, req: FrameRequest) -> PointCloud:
        """Capture, publish the full cloud on ``…/camera/cloud``, reply with its header (no points)."""
        with self._lock:
            seq = next(self._seq)
            frame = self.backend.capture(seq)
            T = self.sensor_pose() if frame.T_world_sensor is None else frame.T_world_sensor
            cloud = PointCloud(points=frame.points, T_world_sensor=T.tolist(), stamp=frame.stamp, seq=seq,
                               intrinsics=frame.intrinsics, sensor_model=frame.sensor_model)
            self._publish(cloud)
            self._log(cloud, T)
            return cloud.model_copy(update={"points": np.zeros((0, 3), np.float32)})

    def _log(self, cloud: PointCloud, T: np.ndarray) -> None:
        def write(rec: rr.RecordingStream) -> None:
            pts = cloud.points.reshape(-1, 3)
            pts = pts[np.isfinite(pts).all(axis=1)]
            step = max(1, len(pts) // self.params.log_max_points)
            rec.log("/camera/sensor", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
            rec.log("/camera/sensor/cloud", rr.Points3D(pts[::step], radii=0.001))
            rec.log("/camera/seq", rr.Scalars(float(cloud.seq)))

        self.rt.log_after_reply(write)   # the executive waits on the capture reply, not on the log


def make_backend(rt: ServiceRuntime, params: CameraParams) -> CameraBackend:
    """The chosen backend, built from its section; BackendError (one line) when it cannot start."""
    context = CameraContext(rt.session, rt.keys, params.frame_timeout_s)
    return CAMERA_BACKENDS.create(params.backend, params.backends, context)


def _run(argv: list[str] | None = None) -> int:
    return run_service("camera", __doc__, CameraParams,
                       lambda rt, params: CameraService(rt, params, make_backend(rt, params), load_robot_model()), argv)


main = exit_on_backend_error(_run, "grasp serve camera")

