"""Sensor data: depth frames from the (sim or real) hardware, point clouds from the camera service."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, PositiveInt

from zgrasp.common.messages.codec import JSON_INF_NAN, ArrayRule, Message
from zgrasp.common.messages.fields import Pose, Seq, Stamp


class CameraIntrinsics(BaseModel):
    """Pinhole model of the depth image a cloud came from (pixels), and its raw depth unit.

    ``depth_scale_m``: metres per raw depth count (1.0 when the depth is already in metres).
    ``distortion_model`` / ``distortion_coeffs`` as in ROS ``sensor_msgs/CameraInfo``
    ("plumb_bob": k1 k2 t1 t2 k3); the cloud's points are already undistorted.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, ser_json_inf_nan=JSON_INF_NAN)

    width_px: PositiveInt
    height_px: PositiveInt
    fx: PositiveFloat
    fy: PositiveFloat
    cx: float
    cy: float
    depth_scale_m: PositiveFloat = 1.0
    distortion_model: str = "plumb_bob"
    distortion_coeffs: list[float] = Field(default_factory=lambda: [0.0] * 5, max_length=14)


class FrameRequest(Message):
    """Ask the hardware for one depth frame (the sim renders it on request)."""

    SCHEMA: ClassVar[str] = "zgrasp/FrameRequest"
    seq: Seq = 0


class DepthFrame(Message):
    """One depth image: metres along the optical z axis, NaN where there is no return.

    Pinhole intrinsics in pixels; ``depth`` is (H, W) float32.
    """

    SCHEMA: ClassVar[str] = "zgrasp/DepthFrame"
    ARRAYS: ClassVar[dict[str, ArrayRule]] = {"depth": ArrayRule("float32", (2,))}
    depth: np.ndarray
    fx: PositiveFloat
    fy: PositiveFloat
    cx: float
    cy: float
    stamp: Stamp
    seq: Seq
    frame_id: str = "sensor_optical"


class PointCloud(Message):
    """Points in the sensor optical frame (z forward, x right, y down), metres, NaN = no return.

    ``points`` is (H, W, 3) organised or (N, 3); ``T_world_sensor`` comes from forward
    kinematics and the hand-eye transform. An empty cloud (N = 0) asks the planner for the latest.
    ``intrinsics`` (when the cloud came from a depth image) and ``sensor_model`` (e.g.
    "sim", "realsense D435 123456789", "ros2 bag /camera/depth/points") say where it came from.
    """

    SCHEMA: ClassVar[str] = "zgrasp/PointCloud"
    ARRAYS: ClassVar[dict[str, ArrayRule]] = {"points": ArrayRule("float32", (2, 3), (3,))}
    points: np.ndarray
    T_world_sensor: Pose = Field(default_factory=lambda: np.eye(4).tolist())
    stamp: Stamp = 0.0
    seq: Seq = 0
    frame_id: str = "sensor_optical"
    intrinsics: CameraIntrinsics | None = None
    sensor_model: str = ""

    @property
    def is_empty(self) -> bool:
        return self.points.size == 0
