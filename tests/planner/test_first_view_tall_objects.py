"""First-view grasps of tall objects seen from the executive's survey view (issue 8), ray-cast as the
offline evaluator does and judged on the true mesh.

- A tall box turned on the table: the modelled hidden back ends at the top's far edge (the
  observed footprint, ``hidden_back_footprint_margin_m``), not at a line across the view through
  the farthest corner, which leaves a wedge wider than the hand: the first view then gives a grasp
  from above instead of asking for another view.
- A standing bottle: the cloud's normals at its silhouette, seen at a grazing angle, turn toward
  the camera; counted in full (``friction_normals_weight`` 1) they refuse its side grasps and the
  planner asks for another view.

The poses are the bench's at seed 3 (the tuning seed; the README reports seed 0).
"""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.bench.episodes import episode_seed
from zgrasp.bench.grasp_check import TrueObject
from zgrasp.bench.offline import Evaluator, _judge
from zgrasp.services.planner.hidden_back import hidden_back, inside_footprint
from zgrasp.services.planner.plane import Plane

TUNING_SEED = 3
UP = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def evaluator() -> Evaluator:
    return Evaluator()


def first_view(ev: Evaluator, name: str, pose: int):
    seed = episode_seed(TUNING_SEED, name, pose)
    spec, T_object, world = ev.place(name, seed)
    points, T = ev.cloud([*ev.table_meshes(), world], ev.survey_pose(), seed, 0)
    return points, T, T_object, TrueObject.from_mesh(spec.visual_mesh(), T_object, 5000, seed=1)


def test_the_footprint_is_the_seen_points_hull_from_above_grown_by_the_margin():
    square = np.array([[0, 0, 0.1], [1, 0, 0.3], [1, 1, 0.2], [0, 1, 0.0], [0.5, 0.5, 0.4]], float)
    queries = np.array([[0.5, 0.5, 0.0], [1.005, 0.5, 0.9], [1.02, 0.5, 0.0], [1.009, 1.009, 0.0], [-0.5, 0.5, 0.0]])
    assert inside_footprint(queries, square, UP, 0.01).tolist() == [True, True, False, True, False]
    line = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    assert inside_footprint(queries, line, UP, 0.01).all()      # no footprint: nothing is cut


def test_the_back_of_a_turned_box_ends_near_its_tops_far_edge(evaluator):
    points, T, T_object, _ = first_view(evaluator, "oatmeal_box", 0)
    p = evaluator.planner_params
    cloud = points.reshape(-1, 3)
    world = cloud[np.isfinite(cloud).all(axis=1)] @ T[:3, :3].T + T[:3, 3]
    local = (world - T_object[:3, 3]) @ T_object[:3, :3]
    near = (np.abs(local[:, 0]) < 0.12) & (np.abs(local[:, 1]) < 0.06) & (local[:, 2] > 0.005)
    seen = world[near]
    table = Plane(UP, -evaluator.params.table_z_m, 0)
    half_thickness = 0.033   # the box is 66 mm thick (its local y)

    def beyond_far_edge(footprint_margin_m):
        back = hidden_back(seen, T[:3, 3], table, p.hidden_back_depth_m, p.hidden_back_samples,
                           p.hidden_back_margin_share, footprint_margin_m)
        back_local = (back - T_object[:3, 3]) @ T_object[:3, :3]
        return float(np.abs(back_local[:, 1]).max() - half_thickness)

    assert beyond_far_edge(None) > 0.015                       # the wedge
    assert beyond_far_edge(p.hidden_back_footprint_margin_m) < p.hidden_back_footprint_margin_m + 0.004


@pytest.mark.parametrize(("name", "pose", "without"), [
    ("oatmeal_box", 0, {"hidden_back_footprint_margin_m": None}),
    ("oatmeal_box", 1, {"hidden_back_footprint_margin_m": None}),
    ("water_bottle", 2, {"friction_normals_weight": 1.0}),
    ("water_bottle", 4, {"friction_normals_weight": 1.0}),
    ("beer_bottle", 3, {"friction_normals_weight": 1.0}),
])
def test_a_tall_object_is_grasped_from_the_first_view(evaluator, name, pose, without):
    points, T, _, truth = first_view(evaluator, name, pose)
    plan = evaluator.planners["multi_approach"]
    # the top's own approach grasps these too (test_top_of_the_object.py), and so do 16-voxel normals (water bottle 4)
    others_off = {"approach_top_slab_m": 0.0, "normal_neighbours": 8}
    before = plan(points, T, evaluator.planner_params.model_copy(update={**others_off, **without}), 0, 0)
    assert before.kind == "next_view", before.reason
    result = plan(points, T, evaluator.planner_params, 0, 0)
    assert result.kind == "grasp", result.reason
    verdict = _judge(evaluator, result.ranked_grasps[0], truth)
    assert verdict.sound, verdict.detail
