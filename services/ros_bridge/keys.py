"""Where a ROS 2 topic lives in Zenoh, for the two ways a ROS 2 graph meets Zenoh.

- ``ros2dds`` (zenoh-bridge-ros2dds / zenoh-plugin-ros2dds): the topic name without its leading
  slash (``/zgrasp/grasp_pose`` -> ``zgrasp/grasp_pose``), optionally under the bridge's
  namespace; the payload is the CDR message, nothing else.
- ``rmw_zenoh`` (ROS 2 nodes running rmw_zenoh_cpp): ``<domain id>/<topic>/<DDS type name>/<type
  hash>``, e.g. ``0/zgrasp/grasp_pose/geometry_msgs::msg::dds_::PoseStamped_/RIHS01_…``; each
  sample carries an attachment (sequence number, source timestamp ns, source GID).
"""

from __future__ import annotations

import struct

_GID_BYTES = 16


def dds_type_name(typename: str) -> str:
    """``geometry_msgs/msg/PoseStamped`` -> ``geometry_msgs::msg::dds_::PoseStamped_``."""
    package, kind, name = typename.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def topic_key(topic: str, typename: str, style: str, domain_id: int = 0, namespace: str = "",
              type_hash: str = "") -> str:
    """The Zenoh key expression of ``topic`` in the given style."""
    name = topic.strip("/")
    if style == "ros2dds":
        return f"{namespace.strip('/')}/{name}" if namespace.strip("/") else name
    if style == "rmw_zenoh":
        return f"{domain_id}/{name}/{dds_type_name(typename)}/{type_hash}"
    raise ValueError(f"unknown key style {style!r} (ros2dds | rmw_zenoh)")


def rmw_zenoh_attachment(sequence_number: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    """rmw_zenoh's per-sample attachment as zenoh-ext serialises it: two little-endian int64, then
    the GID as a sequence (its length as a one-byte varint, 16 bytes)."""
    gid = gid[:_GID_BYTES].ljust(_GID_BYTES, b"\0")
    return struct.pack("<qq", sequence_number, source_timestamp_ns) + bytes([_GID_BYTES]) + gid
