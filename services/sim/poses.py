"""Conversions between SAPIEN poses (quaternion w, x, y, z) and 4x4 homogeneous matrices."""

from __future__ import annotations

import math

import numpy as np
import sapien
from scipy.spatial.transform import Rotation

from zgrasp.services.sim.quaternions import Quat, Vec3


def pose_to_matrix(pose: sapien.Pose) -> np.ndarray:
    """The pose as a 4x4 matrix: the quaternion normalised and expanded in float64 with scipy's
    own arithmetic, bit for bit (``Rotation.from_quat(...).as_matrix()``), at a third of its cost
    (read every physics step while a verdict holds)."""
    w, x, y, z = (float(c) for c in pose.q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    w, x, y, z = w / n, x / n, y / n, z / n
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    px, py, pz = (float(c) for c in pose.p)
    return np.array([[x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw), px],
                     [2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw), py],
                     [2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2, pz],
                     [0.0, 0.0, 0.0, 1.0]])


def matrix_to_pose(T: np.ndarray) -> sapien.Pose:
    x, y, z, w = Rotation.from_matrix(np.asarray(T, dtype=np.float64)[:3, :3]).as_quat()
    return sapien.Pose(p=np.asarray(T[:3, 3], dtype=np.float32), q=np.array([w, x, y, z], dtype=np.float32))



def pose_floats(pose: sapien.Pose) -> tuple[Vec3, Quat]:
    """Position and unit quaternion of a SAPIEN pose as float64 scalars (cheap per-step reads)."""
    w, x, y, z = (float(c) for c in pose.q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    px, py, pz = (float(c) for c in pose.p)
    return (px, py, pz), (w / n, x / n, y / n, z / n)
