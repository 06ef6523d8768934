"""ROS 2 bridge parameters (``config/ros_bridge.toml``)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class RosBridgeParams(BaseModel):
    """Which ROS 2 topics the bridge reads and writes, and how they map to Zenoh keys."""

    model_config = ConfigDict(extra="forbid")

    key_style: Literal["ros2dds", "rmw_zenoh"] = Field("ros2dds", description="see services/ros_bridge/keys.py")
    namespace: str = Field("", description="ros2dds: the bridge's namespace, prefixed to every key")
    domain_id: int = Field(0, ge=0, le=232, description="rmw_zenoh: ROS_DOMAIN_ID")
    type_hashes: dict[str, str] = Field(
        default_factory=dict, description="rmw_zenoh: type name -> RIHS01 hash (Jazzy+); absent: TypeHashNotSupported")
    cloud_topic: str = Field("/camera/depth/points", description="sensor_msgs/PointCloud2 in: planned on arrival")
    tf_topic: str = "/tf"
    tf_static_topic: str = "/tf_static"
    world_frame: str = Field("world", description="frame the plans are expressed in (TF root for the cloud)")
    grasp_pose_topic: str = Field("/zgrasp/grasp_pose", description="geometry_msgs/PoseStamped: the TCP grasp pose")
    grasp_width_topic: str = Field("/zgrasp/grasp_width", description="std_msgs/Float64: object width between the pads, m")
    grasp_opening_topic: str = Field("/zgrasp/grasp_opening", description="std_msgs/Float64: finger opening to pre-shape, m")
    next_view_topic: str = Field("/zgrasp/next_view", description="geometry_msgs/PoseStamped: sensor pose to look from next")
    plan_timeout_s: float = Field(10.0, gt=0)
