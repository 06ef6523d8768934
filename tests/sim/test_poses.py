"""SAPIEN pose -> matrix: bit for bit what scipy's Rotation gives, and the inverse of matrix_to_pose."""

from __future__ import annotations

import numpy as np
import sapien
from scipy.spatial.transform import Rotation

from zgrasp.services.sim.poses import matrix_to_pose, pose_to_matrix


def test_pose_to_matrix_is_scipys_rotation_bit_for_bit():
    rng = np.random.default_rng(7)
    for _ in range(2000):
        q = rng.normal(size=4)
        pose = sapien.Pose(p=rng.normal(size=3).astype(np.float32), q=(q / np.linalg.norm(q)).astype(np.float32))
        w, x, y, z = np.asarray(pose.q, dtype=np.float64)
        expected = np.eye(4)
        expected[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
        expected[:3, 3] = np.asarray(pose.p, dtype=np.float64)
        assert np.array_equal(pose_to_matrix(pose), expected)


def test_matrix_round_trip():
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [0.3, -1.2, 2.5]).as_matrix()
    T[:3, 3] = [0.4, -0.1, 0.25]
    np.testing.assert_allclose(pose_to_matrix(matrix_to_pose(T)), T, atol=1e-6)
