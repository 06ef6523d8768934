"""The cloud's surface normals, which the friction estimate reads, on ray-cast balls (issue 8).

The antipodality step fits each contact point's normal as the least principal axis of its
``normal_neighbours`` nearest voxels (``antipodal.NormalField``). Over 8 voxels of 3 mm the sim
camera's depth noise tilted a ball's normals by 13 degrees at the median and 33 at the 90th
percentile: a tilt of 13 degrees is a friction error of tan 13 = 0.23, against the 0.45 a grasp may
need, and grasps from above that slipped on the true mesh (both contacts 20-30 degrees off) read
as sound. Over 16 voxels (about 1 cm of surface) the error is about half. Here balls of 25-45 mm
radius are ray-cast from the executive's survey view with the sim camera's noise and every object
voxel's normal is compared with the true one, the radius through it.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from zgrasp.bench.offline import Evaluator
from zgrasp.bench.raycast import render_sim_like
from zgrasp.services.planner.antipodal import NormalField
from zgrasp.services.planner.multi_approach import MultiApproachPlanner

BALLS = [(0.025, 4), (0.035, 1), (0.045, 3)]   # (radius m, noise seed)
MEDIAN_MAX_DEG, P90_MAX_DEG = 9.0, 18.0


@pytest.fixture(scope="module")
def evaluator() -> Evaluator:
    return Evaluator()


def normal_errors_deg(evaluator: Evaluator, radius_m: float, seed: int, neighbours: int) -> np.ndarray:
    """Angle (degrees) between each object voxel's fitted normal and the ball's true normal there."""
    centre = np.array([0.5, 0.02, evaluator.params.table_z_m + radius_m])
    ball = trimesh.creation.icosphere(subdivisions=5, radius=radius_m)
    ball.apply_translation(centre)
    points, T = render_sim_like([*evaluator.table_meshes(), ball], evaluator.survey_pose(), evaluator.sim, seed=seed)
    planner = MultiApproachPlanner(points, T, evaluator.planner_params, 0, 0)
    assert planner.segment() is None
    voxels = planner.trace.object_world
    true = (voxels - centre) / np.linalg.norm(voxels - centre, axis=1)[:, None]
    fitted = NormalField(voxels, neighbours).normals_at(voxels)
    return np.degrees(np.arccos(np.clip(np.abs(np.sum(fitted * true, axis=1)), 0.0, 1.0)))


@pytest.mark.parametrize(("radius_m", "seed"), BALLS)
def test_the_normals_of_a_ball_are_near_the_true_ones(evaluator, radius_m, seed):
    errors = normal_errors_deg(evaluator, radius_m, seed, evaluator.planner_params.normal_neighbours)
    assert np.median(errors) < MEDIAN_MAX_DEG and np.percentile(errors, 90) < P90_MAX_DEG, \
        (np.median(errors), np.percentile(errors, 90))
    before = normal_errors_deg(evaluator, radius_m, seed, 8)     # the 8 voxels of the rounds before
    assert np.median(before) > MEDIAN_MAX_DEG + 2.0 and np.percentile(before, 90) > P90_MAX_DEG + 10.0
