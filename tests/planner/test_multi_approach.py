"""Issue 8's planner on ray-cast scenes, judged on the true mesh (``shapes.grasp_problems``).

Run on the paper's planner (``ZGRASP_TEST_PLANNER=force_balance``), the wide box, the top-k and the
every-ranked-hand tests fail (no grasp from the first view, one answer); the short can and the ball
pass there too (they guard the new planner against regressions).
"""

from __future__ import annotations

import numpy as np
import pytest

from . import scenes as S
from . import shapes as P
from .conftest import hand_sample_points, render


def sound_first_grasp(make, params, spec):
    scene, cam = make()
    points, T = render(scene, cam)
    result = P.plan(points, T, params)
    assert result.kind == "grasp", result.reason
    problems = P.grasp_problems(result.grasp, scene, spec, result, points)
    assert not problems, problems
    return result, scene, points


def test_short_can_at_45_degrees_is_grasped_soundly(params, spec):
    sound_first_grasp(P.short_can_scene, params, spec)


def test_wide_box_seen_along_its_long_side_is_grasped_from_the_first_view(params, spec):
    result, _, _ = sound_first_grasp(P.wide_box_scene, params, spec)
    closing = result.grasp.T_world_tcp[:3, 1]
    assert abs(closing[1]) > 0.95                  # across the 60 mm depth, not the 200 mm length
    assert 0.058 < result.grasp.width_m < 0.075          # the 60 mm depth, with the modelled hidden back


@pytest.mark.parametrize("radius", [0.030, 0.038])
def test_ball_is_grasped_across_its_equator(params, spec, radius):
    result, scene, _ = sound_first_grasp(lambda: P.ball_scene(radius), params, spec)
    centre = scene.objects[0].bounds.mean(axis=0)
    origin, closing = result.grasp.T_world_tcp[:3, 3], result.grasp.T_world_tcp[:3, 1]
    # the closing line passes within 6 mm of the centre: the pads squeeze a diameter
    offset = (centre - origin) - ((centre - origin) @ closing) * closing
    depth = np.linspace(-spec.pad_length_m / 2, spec.pad_length_m / 2, 41)
    approach = result.grasp.T_world_tcp[:3, 2]
    assert min(np.linalg.norm(offset - d * approach) for d in depth) < 0.006


def test_top_k_gives_at_least_five_ranked_distinct_grasps_on_a_bottle(params, spec):
    scene, cam = P.bottle_scene()
    points, T = render(scene, cam)
    result = P.plan(points, T, params)
    ranked = result.ranked_grasps
    assert len(ranked) >= params.top_k >= 5, result.reason
    assert P.ranked_in_order([g.approach for g in ranked], [g.score for g in ranked])
    assert ranked[0] is result.grasp
    for a in range(len(ranked)):
        for b in range(a):
            far = np.linalg.norm(ranked[a].T_world_tcp[:3, 3] - ranked[b].T_world_tcp[:3, 3]) >= 0.005
            turned = abs(ranked[a].T_world_tcp[:3, 1] @ ranked[b].T_world_tcp[:3, 1]) < 0.99 or \
                ranked[a].T_world_tcp[:3, 2] @ ranked[b].T_world_tcp[:3, 2] < 0.99
            assert far or turned, (a, b)
    for g in ranked:
        assert set(g.score_parts) >= {"xoy_delta", "xoz_diff", "friction", "table_clearance", "com_offset"}


@pytest.mark.parametrize("make", [P.short_can_scene, P.wide_box_scene, P.ball_scene, P.bottle_scene],
                         ids=["can", "wide box", "ball", "bottle"])
def test_no_ranked_open_hand_enters_the_true_mesh_or_the_table(params, spec, make):
    scene, cam = make()
    points, T = render(scene, cam)
    result = P.plan(points, T, params)
    assert result.ranked_grasps, result.reason
    for rank, g in enumerate(result.ranked_grasps):
        hand = hand_sample_points(g.T_world_tcp, g.opening_m, spec)
        assert hand[:, 2].min() - scene.table_height_m >= P.FINGER_TABLE_MARGIN_M, rank
        assert not S.occupancy(scene.objects, hand).any(), rank
