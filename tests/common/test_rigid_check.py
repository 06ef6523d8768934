"""``rigid_transform_error`` (Python floats, for speed) gives the verdict of the plain numpy definition."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from zgrasp.common.geometry import RIGID_TOLERANCE, rigid_transform_error


def numpy_verdict(T: np.ndarray) -> str | None:
    """The definition: 4x4, finite, last row [0, 0, 0, 1], R^T R = I and det R > 0, each within
    ``np.allclose(..., atol=RIGID_TOLERANCE)``; the first check that fails names the problem."""
    if T.shape != (4, 4):
        return "shape"
    if not np.isfinite(T).all():
        return "NaN or infinite"
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=RIGID_TOLERANCE):
        return "last row"
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=RIGID_TOLERANCE):
        return "orthonormal"
    if np.linalg.det(R) < 0:
        return "reflection"
    return None


def perturbed_pose(rng: np.random.Generator, kind: int) -> np.ndarray:
    """A random rigid pose, then (by ``kind``) its rotation or last row nudged by about the
    tolerance, a column flipped, an entry made NaN or infinite, or its rotation scaled slightly."""
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
    T[:3, 3] = rng.normal(size=3)
    scale = 10 ** rng.uniform(-6, -3)
    if kind == 1:
        T[:3, :3] += rng.normal(scale=scale, size=(3, 3))
    elif kind == 2:
        T[3] += rng.normal(scale=scale, size=4)
    elif kind == 3:
        T[:3, int(rng.integers(3))] *= -1.0
    elif kind == 4:
        T[rng.integers(4), rng.integers(4)] = rng.choice([np.nan, np.inf, -np.inf])
    elif kind == 5:
        T[:3, :3] *= 1.0 + rng.normal(scale=5e-5)
    return T


def test_the_verdict_matches_the_numpy_definition_near_the_tolerance_too():
    rng = np.random.default_rng(7)
    verdicts = {}
    for n in range(6000):
        T = perturbed_pose(rng, n % 6)
        expected, got = numpy_verdict(T), rigid_transform_error(T)
        assert (got is None) == (expected is None), (T, expected, got)
        if expected is not None:
            assert expected in got
        verdicts[expected] = verdicts.get(expected, 0) + 1
    # every verdict, and the boundary on both sides, was exercised
    assert set(verdicts) == {None, "NaN or infinite", "last row", "orthonormal", "reflection"}
    assert min(verdicts.values()) > 200


@pytest.mark.parametrize("pose", [np.eye(3), np.zeros((4, 4, 1)), [[1.0, 0.0], [0.0, 1.0]]])
def test_a_pose_that_is_not_4x4_names_its_shape(pose):
    assert "must be 4x4" in rigid_transform_error(pose)


def test_nested_lists_are_checked_as_arrays_are():
    T = np.eye(4)
    T[:3, 3] = (0.1, -0.2, 0.3)
    assert rigid_transform_error(T.tolist()) is None
    T[0, 0] = -1.0
    assert "reflection" in rigid_transform_error(T.tolist())
