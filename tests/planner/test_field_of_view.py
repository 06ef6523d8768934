"""The object runs out of the image (issue 8): a tall box at the far edge of the survey view, its top's
far edge above the top of the image. Sized to what the image holds, today's first grasp closes its far
finger onto the part the camera cut off; refusing the grasps with an open finger beyond the border next
to the object, the planner's first grasp (or its next view) is sound on the true mesh. When no grasp of
the first view is left, the next view looks at the object again from the same side, farther back and
centred: the whole box is in the image and its grasp is sound.

The pure parts run on a made image: the pinhole fitted from an organised cloud is the renderer's, and
the border spans and the beyond-the-border test read pixels as the image does. The pose is the
bench's at seed 3 (the tuning seed).
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.planner.scenes import pixel_rays
from tests.planner.test_first_view_tall_objects import TUNING_SEED, first_view
from zgrasp.bench.episodes import episode_seed
from zgrasp.bench.offline import Evaluator, _judge
from zgrasp.services.planner.acquire import acquire
from zgrasp.services.planner.field_of_view import (
    beyond_border_spans,
    border_spans,
    pinhole,
    pixels_at_border,
    project,
)

HEIGHT, WIDTH = 48, 64


@pytest.fixture(scope="module")
def evaluator() -> Evaluator:
    return Evaluator()


def organised_cloud(hfov_deg: float = 60.0, depth_m: float = 0.5) -> np.ndarray:
    cloud = pixel_rays(WIDTH, HEIGHT, hfov_deg) * depth_m
    cloud[::7, ::5] = np.nan                     # no-return pixels do not move the fit
    return cloud


def test_the_fitted_pinhole_projects_each_pixels_ray_back_onto_its_pixel():
    cloud = organised_cloud()
    camera = pinhole(cloud)
    rays = pixel_rays(WIDTH, HEIGHT, 60.0).reshape(-1, 3)
    rows, cols = np.divmod(np.arange(HEIGHT * WIDTH), WIDTH)
    np.testing.assert_allclose(project(camera, 0.8 * rays), np.column_stack([rows, cols]), atol=1e-6)


def test_the_object_spans_along_each_side_of_the_image():
    index = np.array([0 * WIDTH + 10, 0 * WIDTH + 20, 1 * WIDTH + 30, 20 * WIDTH + 63, 25 * WIDTH + 63, 10 * WIDTH + 30])
    spans = border_spans(index, (HEIGHT, WIDTH), 2)
    assert spans[0].tolist() == [10, 30]          # top: columns 10..30 (row 1 is within the margin)
    assert spans[3].tolist() == [20, 25]          # right: rows 20..25
    assert np.isinf(spans[1]).all() and np.isinf(spans[2]).all()
    assert pixels_at_border(index, (HEIGHT, WIDTH), 2) == 5


def test_a_point_beyond_the_border_counts_only_next_to_where_the_object_meets_it():
    camera = pinhole(organised_cloud())
    spans = border_spans(np.array([0 * WIDTH + 30]), (HEIGHT, WIDTH), 2)     # the object meets the top at column 30
    rays = pixel_rays(WIDTH, HEIGHT, 60.0)
    above = lambda col: (rays[0, col] - [0, 3 * rays[1, 0, 1] - 3 * rays[0, 0, 1], 0]) * 0.5  # noqa: E731  3 rows above the top
    assert beyond_border_spans(camera, (HEIGHT, WIDTH), spans, 4.0, above(32)[None])
    assert not beyond_border_spans(camera, (HEIGHT, WIDTH), spans, 4.0, above(50)[None])   # beyond, but far from it
    assert not beyond_border_spans(camera, (HEIGHT, WIDTH), spans, 4.0, (rays[10, 32] * 0.5)[None])  # inside the image
    assert beyond_border_spans(camera, (HEIGHT, WIDTH), spans, 4.0, np.array([[0.0, 0.0, -0.1]]))  # behind the camera


def test_a_box_running_out_of_the_image_is_not_grasped_by_its_unseen_part(evaluator):
    points, T, _, truth = first_view(evaluator, "oatmeal_box", 11)
    plan = evaluator.planners["multi_approach"]
    # before: neither the border check nor the far pad's slack (which came later and gets past this box's
    # unseen part too)
    before = plan(points, T, evaluator.planner_params.model_copy(update={"view_border_min_pixels": 0,
                                                                         "far_pad_slack_share": 0.0}), 0, 0)
    assert before.kind == "grasp", before.reason
    assert "hits the object" in _judge(evaluator, before.ranked_grasps[0], truth).verdict
    result = plan(points, T, evaluator.planner_params, 0, 0)
    assert any("beyond the image's border" in c.outcome for c in result.trace.candidates)
    if result.kind == "grasp":
        verdict = _judge(evaluator, result.ranked_grasps[0], truth)
        assert verdict.sound, verdict.detail
    else:
        assert result.kind == "next_view", result.reason


@pytest.mark.parametrize("pose", [4, 13])
def test_the_next_view_of_a_box_that_ran_out_of_the_image_sees_all_of_it(evaluator, pose):
    seed = episode_seed(TUNING_SEED, "oatmeal_box", pose)
    _, _, world = evaluator.place("oatmeal_box", seed)
    points, T, _, truth = first_view(evaluator, "oatmeal_box", pose)
    params, plan = evaluator.planner_params, evaluator.planners["multi_approach"]
    assert pixels_at_border(acquire(points, T, params).object_point_index, points.shape[:2], 2) > 0
    result = plan(points, T, params, 0, 0)
    assert result.kind == "next_view" and result.next_view.rule == "recentred", result.reason
    points, T = evaluator.cloud([*evaluator.table_meshes(), world], result.next_view.T_world_sensor, seed, 1)
    assert pixels_at_border(acquire(points, T, params).object_point_index, points.shape[:2], 2) == 0
    second = plan(points, T, params, 1, 0)
    assert second.kind == "grasp", second.reason
    verdict = _judge(evaluator, second.ranked_grasps[0], truth)
    assert verdict.sound, verdict.detail
