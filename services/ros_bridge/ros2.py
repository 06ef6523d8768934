"""zgrasp messages <-> ROS 2 messages (rosbags' typestore, ROS 2 Humble definitions), without ROS.

Used by ``grasp record`` (MCAP), the ``replay`` camera (ROS 2 bags and MCAP) and the ROS 2
bridge service (CDR on Zenoh). Frames: clouds are in the sensor optical frame (``frame_id`` of
the cloud, default ``sensor_optical``); ``T_world_sensor`` travels as a TF edge from the world
frame to it. Stamps are seconds as float <-> ``builtin_interfaces/Time`` (sec, nanosec).
"""

from __future__ import annotations

import bisect
import math
import threading
from functools import lru_cache
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from zgrasp.common.geometry import make_transform
from zgrasp.common.messages.sensing import CameraIntrinsics

POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
IMAGE = "sensor_msgs/msg/Image"
JOINT_STATE = "sensor_msgs/msg/JointState"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
FLOAT64 = "std_msgs/msg/Float64"
FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"
_FLOAT32_FIELD = 7  # sensor_msgs/PointField.FLOAT32
_NS_PER_S = 1_000_000_000


@lru_cache(maxsize=1)
def typestore():
    """The ROS 2 Humble message definitions (sensor_msgs, geometry_msgs, tf2_msgs, std_msgs)."""
    return get_typestore(Stores.ROS2_HUMBLE)


def msg_type(name: str) -> Any:
    return typestore().types[name]


def serialize(msg: Any, typename: str) -> bytes:
    """CDR bytes (with the 4-byte encapsulation header) of a typestore message."""
    return bytes(typestore().serialize_cdr(msg, typename))


def deserialize(data: bytes, typename: str) -> Any:
    return typestore().deserialize_cdr(data, typename)


def msgdef(typename: str) -> str:
    """The ``ros2msg`` schema text of a type (its definition and every nested one)."""
    return typestore().generate_msgdef(typename, ros_version=2)[0]


# --------------------------------------------------------------------------- time and header
def stamp_ns(stamp_s: float) -> int:
    return round(stamp_s * _NS_PER_S)


def ros_time(stamp_s: float) -> Any:
    sec, nanosec = divmod(stamp_ns(stamp_s), _NS_PER_S)
    return msg_type("builtin_interfaces/msg/Time")(sec=int(sec), nanosec=int(nanosec))


def seconds(time: Any) -> float:
    return time.sec + time.nanosec / _NS_PER_S


def header(stamp_s: float, frame_id: str) -> Any:
    return msg_type("std_msgs/msg/Header")(stamp=ros_time(stamp_s), frame_id=frame_id)


# --------------------------------------------------------------------------- clouds and images
def pointcloud2(points: np.ndarray, stamp_s: float, frame_id: str) -> Any:
    """``sensor_msgs/PointCloud2`` of float32 x, y, z; (H, W, 3) stays organised, (N, 3) is 1 x N."""
    pts = np.ascontiguousarray(points, dtype="<f4")
    h, w = pts.shape[:2] if pts.ndim == 3 else (1, pts.shape[0])
    field = msg_type("sensor_msgs/msg/PointField")
    fields = [field(name=n, offset=4 * i, datatype=_FLOAT32_FIELD, count=1) for i, n in enumerate("xyz")]
    return msg_type(POINTCLOUD2)(
        header=header(stamp_s, frame_id), height=h, width=w, fields=fields, is_bigendian=False,
        point_step=12, row_step=12 * w, data=pts.reshape(-1).view(np.uint8), is_dense=bool(np.isfinite(pts).all()))


def points_from_pointcloud2(msg: Any) -> np.ndarray:
    """float32 (H, W, 3) (organised, height > 1) or (N, 3) points of a PointCloud2 with float32 x, y, z."""
    by_name = {f.name: f for f in msg.fields}
    missing = [n for n in "xyz" if n not in by_name]
    if missing:
        raise ValueError(f"PointCloud2 has no field(s) {missing} (fields: {sorted(by_name)})")
    if any(by_name[n].datatype != _FLOAT32_FIELD for n in "xyz"):
        raise ValueError("PointCloud2 x, y, z must be FLOAT32")
    order = ">" if msg.is_bigendian else "<"
    dtype = np.dtype({"names": list("xyz"), "formats": [order + "f4"] * 3,
                      "offsets": [by_name[n].offset for n in "xyz"], "itemsize": msg.point_step})
    raw = np.asarray(msg.data, np.uint8)
    if raw.size < msg.height * msg.row_step or msg.row_step < msg.width * msg.point_step:
        raise ValueError(f"PointCloud2 data is {raw.size} bytes, expected {msg.height} rows of {msg.row_step}")
    rows = raw[:msg.height * msg.row_step].reshape(msg.height, msg.row_step)[:, :msg.width * msg.point_step]
    rec = np.ascontiguousarray(rows).view(dtype).reshape(msg.height, msg.width)
    pts = np.stack([rec["x"], rec["y"], rec["z"]], axis=-1).astype(np.float32)
    return pts if msg.height > 1 else pts.reshape(-1, 3)


def camera_info(intrinsics: CameraIntrinsics, stamp_s: float, frame_id: str) -> Any:
    """``sensor_msgs/CameraInfo`` of a pinhole depth image (K, P, D)."""
    i = intrinsics
    K = np.array([i.fx, 0, i.cx, 0, i.fy, i.cy, 0, 0, 1], float)
    P = np.array([i.fx, 0, i.cx, 0, 0, i.fy, i.cy, 0, 0, 0, 1, 0], float)
    roi = msg_type("sensor_msgs/msg/RegionOfInterest")(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return msg_type(CAMERA_INFO)(
        header=header(stamp_s, frame_id), height=i.height_px, width=i.width_px, distortion_model=i.distortion_model,
        d=np.asarray(i.distortion_coeffs, float), k=K, r=np.eye(3).reshape(-1), p=P, binning_x=0, binning_y=0, roi=roi)


def intrinsics_from_camera_info(msg: Any, depth_scale_m: float = 1.0) -> CameraIntrinsics:
    k = np.asarray(msg.k, float)
    return CameraIntrinsics(width_px=msg.width, height_px=msg.height, fx=k[0], fy=k[4], cx=k[2], cy=k[5],
                            depth_scale_m=depth_scale_m, distortion_model=msg.distortion_model or "plumb_bob",
                            distortion_coeffs=list(np.asarray(msg.d, float)) or [0.0] * 5)


def depth_image(msg: Any) -> tuple[np.ndarray, float]:
    """Raw depth of a ``sensor_msgs/Image`` (16UC1/mono16 counts, or 32FC1 metres) and its unit:
    (array, 1.0) for metres, (array, None) for counts whose scale the caller supplies."""
    kinds = {"16UC1": "u2", "mono16": "u2", "32FC1": "f4"}
    if msg.encoding not in kinds:
        raise ValueError(f"depth image encoding {msg.encoding!r} is not one of {sorted(kinds)}")
    dt = np.dtype((">" if msg.is_bigendian else "<") + kinds[msg.encoding])
    rows = np.asarray(msg.data, np.uint8).reshape(msg.height, msg.step)[:, :msg.width * dt.itemsize]
    img = np.ascontiguousarray(rows).view(dt).reshape(msg.height, msg.width)
    return img, (1.0 if kinds[msg.encoding] == "f4" else None)


# --------------------------------------------------------------------------- poses and TF
def transform_stamped(T: np.ndarray, stamp_s: float, parent: str, child: str) -> Any:
    x, y, z, w = Rotation.from_matrix(np.asarray(T, float)[:3, :3]).as_quat()
    tr = msg_type("geometry_msgs/msg/Transform")(
        translation=msg_type("geometry_msgs/msg/Vector3")(x=float(T[0][3]), y=float(T[1][3]), z=float(T[2][3])),
        rotation=msg_type("geometry_msgs/msg/Quaternion")(x=x, y=y, z=z, w=w))
    return msg_type("geometry_msgs/msg/TransformStamped")(header=header(stamp_s, parent), child_frame_id=child, transform=tr)


def tf_message(transforms: list[Any]) -> Any:
    return msg_type(TF_MESSAGE)(transforms=transforms)


def matrix(translation: Any, rotation: Any) -> np.ndarray:
    """4x4 of a ROS translation (Vector3 / Point) and quaternion."""
    R = Rotation.from_quat([rotation.x, rotation.y, rotation.z, rotation.w]).as_matrix()
    return make_transform(R, np.array([translation.x, translation.y, translation.z]))


def pose_stamped(T: np.ndarray, stamp_s: float, frame_id: str) -> Any:
    x, y, z, w = Rotation.from_matrix(np.asarray(T, float)[:3, :3]).as_quat()
    pose = msg_type("geometry_msgs/msg/Pose")(
        position=msg_type("geometry_msgs/msg/Point")(x=float(T[0][3]), y=float(T[1][3]), z=float(T[2][3])),
        orientation=msg_type("geometry_msgs/msg/Quaternion")(x=x, y=y, z=z, w=w))
    return msg_type(POSE_STAMPED)(header=header(stamp_s, frame_id), pose=pose)


def joint_state(names: list[str], positions: np.ndarray, velocities: np.ndarray, stamp_s: float) -> Any:
    return msg_type(JOINT_STATE)(header=header(stamp_s, ""), name=list(names), position=np.asarray(positions, float),
                                 velocity=np.asarray(velocities, float), effort=np.zeros(0))


def float64(value: float) -> Any:
    return msg_type(FLOAT64)(data=float(value))


def float64_array(T: Any) -> Any:
    """A 4x4 as ``std_msgs/Float64MultiArray`` (row-major, layout dims rows x cols): exact float64."""
    dim = msg_type("std_msgs/msg/MultiArrayDimension")
    layout = msg_type("std_msgs/msg/MultiArrayLayout")(dim=[dim(label="rows", size=4, stride=16),
                                                          dim(label="cols", size=4, stride=4)], data_offset=0)
    return msg_type(FLOAT64_ARRAY)(layout=layout, data=np.asarray(T, float).reshape(-1))


def matrix_from_array(msg: Any) -> np.ndarray:
    data = np.asarray(msg.data, float)
    if data.shape != (16,):
        raise ValueError(f"a pose array must hold 16 values, got {data.shape[0]}")
    return data.reshape(4, 4)


class TfBuffer:
    """TF edges over time (``tf2_msgs/TFMessage``); ``lookup`` composes the chain to a root frame
    from the newest transform of each edge at or before the stamp (static edges: any time)."""

    def __init__(self) -> None:
        self._edges: dict[str, tuple[str, list[float], list[np.ndarray]]] = {}  # child -> (parent, stamps, T)
        self._lock = threading.Lock()   # TF arrives on Zenoh's threads, lookups come from the planning thread

    def add(self, msg: Any, static: bool = False) -> None:
        for t in msg.transforms:
            stamp = -math.inf if static else seconds(t.header.stamp)
            T = matrix(t.transform.translation, t.transform.rotation)
            with self._lock:
                _parent, stamps, Ts = self._edges.setdefault(t.child_frame_id, (t.header.frame_id, [], []))
                k = bisect.bisect_right(stamps, stamp)
                stamps.insert(k, stamp)
                Ts.insert(k, T)

    def lookup(self, target: str, source: str, stamp_s: float) -> np.ndarray | None:
        """T_target_source, or None when the chain does not reach ``target`` by ``stamp_s``."""
        with self._lock:
            return self._lookup(target, source, stamp_s)

    def _lookup(self, target: str, source: str, stamp_s: float) -> np.ndarray | None:
        T, frame, hops = np.eye(4), source, 0
        while frame != target:
            edge = self._edges.get(frame)
            if edge is None or hops > len(self._edges):
                return None
            parent, stamps, Ts = edge
            k = bisect.bisect_right(stamps, stamp_s + 1e-9) - 1
            if k < 0:
                return None
            T, frame, hops = Ts[k] @ T, parent, hops + 1
        return T
