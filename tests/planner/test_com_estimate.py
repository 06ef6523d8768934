"""The centre-of-mass estimate across the table (issue 8): the area centroid of the footprint of the
observed points and the modelled back, not the points' mean, which leans toward the camera (it
samples the surface it faces densely). Ray-cast as the offline evaluator does, at the bench's
tuning seed 3; the truth is the mesh's own centre of mass."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.bench.episodes import episode_seed
from zgrasp.bench.offline import Evaluator
from zgrasp.services.planner.hidden_back import centre_of_mass_estimate, footprint_centroid
from zgrasp.services.planner.multi_approach import MultiApproachPlanner

TUNING_SEED = 3
UP = np.array([0.0, 0.0, 1.0])


def test_the_footprint_centroid_ignores_how_densely_each_part_was_sampled():
    rng = np.random.default_rng(0)
    square = rng.uniform(-0.05, 0.05, (200, 2))
    front = np.column_stack([rng.uniform(-0.05, 0.05, 2000), rng.uniform(-0.05, -0.04, 2000)])  # the side faced
    both = np.vstack([square, front, [[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]]])
    assert np.linalg.norm(footprint_centroid(both)) < 1e-9
    assert abs(both.mean(axis=0)[1]) > 0.03                       # the mean leans to the dense side
    assert footprint_centroid(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])) is None   # a line has no area


def test_the_height_is_the_points_mean_and_a_degenerate_footprint_falls_back_to_it():
    points = np.array([[0.0, 0.0, 0.1], [0.1, 0.0, 0.2], [0.1, 0.1, 0.3], [0.0, 0.1, 0.0], [0.0, 0.0, 0.4]])
    estimate = centre_of_mass_estimate(points, np.zeros((0, 3)), UP)
    assert estimate == pytest.approx([0.05, 0.05, 0.2])
    line = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.1], [0.3, 0.0, 0.5]])
    assert centre_of_mass_estimate(line, np.zeros((0, 3)), UP) == pytest.approx(line.mean(axis=0))


@pytest.fixture(scope="module")
def evaluator() -> Evaluator:
    return Evaluator()


@pytest.mark.parametrize(("name", "pose"), [("water_bottle", 0), ("water_bottle", 1), ("oatmeal_box", 1)])
def test_the_estimate_is_near_the_true_centre_of_mass_where_the_points_mean_is_not(evaluator, name, pose):
    seed = episode_seed(TUNING_SEED, name, pose)
    _, _, world = evaluator.place(name, seed)
    points, T = evaluator.cloud([*evaluator.table_meshes(), world], evaluator.survey_pose(), seed, 0)
    planner = MultiApproachPlanner(points, T, evaluator.planner_params, 0, 0)
    planner.run()

    def across_table_mm(v: np.ndarray) -> float:
        d = v - world.center_mass
        return float(np.linalg.norm(d - (d @ UP) * UP)) * 1000

    mean = np.concatenate([planner.trace.object_world, planner.back]).mean(axis=0)
    assert across_table_mm(planner.com) < 5.0
    assert across_table_mm(mean) > 10.0
