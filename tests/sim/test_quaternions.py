"""The scalar pose helpers of the verdict's hold loop against 4x4 matrices and scipy."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from zgrasp.services.sim.quaternions import pose_drift, quat_rotate, relative_pose


def _random_pose(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return tuple(rng.normal(size=3)), tuple(q)  # position, (w, x, y, z)


def _matrix(pose):
    p, (w, x, y, z) = pose
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
    T[:3, 3] = p
    return T


def test_rotation_and_relative_pose_match_matrices():
    rng = np.random.default_rng(11)
    for _ in range(300):
        a, b = _random_pose(rng), _random_pose(rng)
        v = rng.normal(size=3)
        np.testing.assert_allclose(quat_rotate(a[1], tuple(v)), _matrix(a)[:3, :3] @ v, atol=1e-12)
        np.testing.assert_allclose(_matrix(relative_pose(a, b)), np.linalg.inv(_matrix(a)) @ _matrix(b), atol=1e-12)


def test_drift_is_the_distance_and_the_angle_between_poses():
    rng = np.random.default_rng(12)
    for angle in (0.0, 1e-9, 1e-4, 0.3, 3.0):
        a = _random_pose(rng)
        axis = rng.normal(size=3)
        turn = Rotation.from_rotvec(angle * axis / np.linalg.norm(axis))
        x, y, z, w = (turn * Rotation.from_quat([*a[1][1:], a[1][0]])).as_quat()
        shift = rng.normal(size=3) * 0.01
        b = (tuple(np.add(a[0], shift)), (w, x, y, z))
        d, rot = pose_drift(a, b)
        assert abs(d - np.linalg.norm(shift)) < 1e-15
        assert abs(rot - angle) < 1e-12
