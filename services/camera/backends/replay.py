"""``replay``: recorded clouds instead of a sensor — zgrasp's own ``.npz`` clouds (one file or a
folder in name order), or a ROS 2 recording (a rosbag2 folder, sqlite3 or MCAP, or a bare
``.mcap`` file such as ``grasp record`` writes) with ``sensor_msgs/PointCloud2`` on
``cloud_topic``, or ``sensor_msgs/Image`` depth on ``depth_topic`` with ``CameraInfo``.

From a ROS recording the cloud's pose comes, when ``pose_from_recording``, from the exact poses
``grasp record`` writes on ``pose_topic`` (one per cloud, in order), else from its TF
(``world_frame`` -> the cloud's ``frame_id``); otherwise, and for ``.npz``, the service stamps it
by forward kinematics as for a live sensor. Frames play in order and loop.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from zgrasp.common.backends import BackendError
from zgrasp.services.camera.backends.base import CameraContext, CameraFrame
from zgrasp.services.camera.depth import DepthFilters, DepthPipeline


class ReplayConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    path: str = Field("", description="an .npz cloud, a folder of them, a rosbag2 folder or an .mcap file")
    cloud_topic: str = Field("/camera/depth/points", description="PointCloud2 topic of a ROS recording")
    depth_topic: str = Field("", description="sensor_msgs/Image depth topic (used when set, instead of cloud_topic)")
    camera_info_topic: str = Field("/camera/depth/camera_info", description="CameraInfo of the depth topic")
    depth_scale_m: float = Field(0.001, gt=0, description="metres per count of a 16UC1 depth image")
    tf_topics: list[str] = Field(default_factory=lambda: ["/tf", "/tf_static"])
    world_frame: str = Field("world", description="TF frame the planner's world is")
    pose_topic: str = Field("/zgrasp/camera/T_world_sensor",
                            description="exact poses written by grasp record (preferred over TF when present)")
    pose_from_recording: bool = Field(True, description="T_world_sensor from the recording (exact poses, else TF)")
    filters: DepthFilters = Field(default_factory=lambda: DepthFilters(min_range_m=0.0, max_range_m=1e3))


class ReplayCamera:
    Config = ReplayConfig

    def __init__(self, config: ReplayConfig, context: CameraContext | None = None):
        path = Path(config.path)
        if not config.path or not path.exists():
            raise BackendError(f"replay camera: no recording at {config.path!r} (set backends.replay.path)")
        npz = sorted(path.glob("*.npz")) if path.is_dir() else ([path] if path.suffix == ".npz" else [])
        self._source = NpzSource(npz) if npz else RosSource(path, config)
        self._frames: Iterator[CameraFrame] = iter(())

    def capture(self, seq: int) -> CameraFrame:
        frame = next(self._frames, None)
        if frame is None:  # start (again) from the first frame
            self._frames = self._source.frames()
            frame = next(self._frames, None)
        if frame is None:
            raise BackendError("replay camera: the recording has no frames")
        return frame

    def close(self) -> None:
        self._source.close()


class NpzSource:
    """``points`` (and optionally ``stamp``) of each ``.npz`` file."""

    def __init__(self, files: list[Path]):
        self.files = files

    def frames(self) -> Iterator[CameraFrame]:
        for f in self.files:
            with np.load(f) as data:
                stamp = float(data["stamp"]) if "stamp" in data else 0.0
                yield CameraFrame(np.asarray(data["points"], dtype=np.float32), stamp, sensor_model=f"replay {f.name}")

    def close(self) -> None:
        pass


class RosSource:
    """Clouds (or depth images) of a ROS 2 recording, read with rosbags; TF read up front."""

    def __init__(self, path: Path, config: ReplayConfig):
        from rosbags.highlevel import AnyReader, AnyReaderError

        from zgrasp.services.ros_bridge import ros2

        self.ros2, self.config = ros2, config
        self.topic = config.depth_topic or config.cloud_topic
        try:
            self.reader = AnyReader([path], default_typestore=ros2.typestore())
            self.reader.open()
        except (AnyReaderError, OSError, ValueError) as e:
            raise BackendError(f"replay camera: cannot read {path} as a ROS 2 recording: {e}") from None
        topics = {c.topic: c for c in self.reader.connections}
        if self.topic not in topics:
            self.reader.close()
            raise BackendError(f"replay camera: no topic {self.topic!r} in {path} (topics: {', '.join(sorted(topics))})")
        self.connection = topics[self.topic]
        self.tf = ros2.TfBuffer()
        self.info = None
        self.poses: list[np.ndarray] = []  # exact poses, one per cloud in file order (grasp record)
        wanted = [topics[t] for t in config.tf_topics if t in topics]
        info_conn, pose_conn = topics.get(config.camera_info_topic), topics.get(config.pose_topic)
        extra = [c for c in (info_conn, pose_conn) if c is not None]
        side = wanted + extra  # (an empty list would make rosbags read every topic)
        for conn, _, raw in self.reader.messages(connections=side) if side else ():
            msg = self.reader.deserialize(raw, conn.msgtype)
            if conn is info_conn:
                self.info = self.info or msg
            elif conn is pose_conn:
                self.poses.append(ros2.matrix_from_array(msg))
            else:
                self.tf.add(msg, static=conn.topic.endswith("_static"))
        if config.depth_topic and self.info is None:
            self.reader.close()
            raise BackendError(f"replay camera: depth topic {self.topic!r} needs CameraInfo on {config.camera_info_topic!r}")
        self.pipeline = DepthPipeline(config.filters) if config.depth_topic else None

    def frames(self) -> Iterator[CameraFrame]:
        messages = self.reader.messages(connections=[self.connection])
        for k, (conn, _, raw) in enumerate(messages):
            msg = self.reader.deserialize(raw, conn.msgtype)
            yield self._frame(msg, k)

    def _frame(self, msg, k: int) -> CameraFrame:
        ros2, cfg = self.ros2, self.config
        stamp = ros2.seconds(msg.header.stamp)
        intrinsics = None
        if self.pipeline is not None:
            raw, unit = ros2.depth_image(msg)
            intrinsics = ros2.intrinsics_from_camera_info(self.info, unit or cfg.depth_scale_m)
            points, intrinsics = self.pipeline(raw, intrinsics)
        else:
            points = ros2.points_from_pointcloud2(msg)
            if self.info is not None:
                intrinsics = ros2.intrinsics_from_camera_info(self.info)
        T = self._pose(msg, stamp, k)
        return CameraFrame(points, stamp, intrinsics, f"ros2 {self.topic}", T)

    def _pose(self, msg, stamp: float, k: int) -> np.ndarray | None:
        """The exact pose ``grasp record`` wrote for cloud ``k``, else the TF chain, else None."""
        if not self.config.pose_from_recording:
            return None
        if len(self.poses) > k:
            return self.poses[k]
        return self.tf.lookup(self.config.world_frame, msg.header.frame_id, stamp)

    def close(self) -> None:
        self.reader.close()
