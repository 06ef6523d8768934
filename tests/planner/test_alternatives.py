"""When the arm cannot execute an answer, the planner's next best (``alternative`` = k)."""

import numpy as np

from tests.planner import scenes as S
from tests.planner.conftest import assert_grasp_collision_free, render
from zgrasp.services.planner.pipeline import PASSED_OVER, plan

TH = 0.75


def cylinder_cloud():
    scene = S.Scene([S.on_table(S.cylinder(0.035, 0.15), TH)], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.075), 0.5, 40, 10), seed=3)
    return scene, points, T


def test_alternatives_are_other_collision_free_grasps_in_ranked_order(params, spec):
    scene, points, T = cylinder_cloud()
    first, second = plan(points, T, params), plan(points, T, params, alternative=1)
    assert first.kind == second.kind == "grasp", (first.reason, second.reason)
    assert second.grasp.rectangle != first.grasp.rectangle
    assert second.grasp.xoy_angle_rad >= first.grasp.xoy_angle_rad - params.xoy_angle_tie_rad
    assert [c.outcome for c in second.trace.candidates].count(PASSED_OVER) == 1
    assert_grasp_collision_free(second, scene, spec, points)
    moved = np.linalg.norm(second.grasp.T_world_tcp[:3, 3] - first.grasp.T_world_tcp[:3, 3])
    assert moved >= params.candidate_min_spacing_m - 1e-9


def test_when_no_grasp_is_left_the_answer_is_a_next_view_then_no_grasp(params):
    _, points, T = cylinder_cloud()
    exhausted = plan(points, T, params, alternative=1000)
    assert exhausted.kind == "next_view", exhausted.reason
    assert "no grasp left" in exhausted.reason
    last_view = plan(points, T, params, view_index=params.max_views - 1, alternative=1000)
    assert last_view.kind == "no_grasp" and last_view.failed_step == "alternative"
