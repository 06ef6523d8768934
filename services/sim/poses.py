"""Conversions between SAPIEN poses (quaternion w, x, y, z) and 4x4 homogeneous matrices."""

from __future__ import annotations

import numpy as np
import sapien
from scipy.spatial.transform import Rotation


def pose_to_matrix(pose: sapien.Pose) -> np.ndarray:
    T = np.eye(4)
    q = np.asarray(pose.q, dtype=np.float64)  # w, x, y, z
    T[:3, :3] = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    T[:3, 3] = np.asarray(pose.p, dtype=np.float64)
    return T


def matrix_to_pose(T: np.ndarray) -> sapien.Pose:
    x, y, z, w = Rotation.from_matrix(np.asarray(T, dtype=np.float64)[:3, :3]).as_quat()
    return sapien.Pose(p=np.asarray(T[:3, 3], dtype=np.float32), q=np.array([w, x, y, z], dtype=np.float32))
