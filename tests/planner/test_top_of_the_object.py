"""Straight down over the object's top alone (issue 8): a bottle's neck, a spray bottle's head.

From above, the outline of the whole object is its body's: a hand sized to it comes down onto the
neck or the head with its palm, and from the line of sight the oblique body gives no balanced
sides, so the first view asks for another or gives a grasp that slips. The approach over only the
object's top ``approach_top_slab_m`` (the part the hand meets first, with its own contour, G and
seen hull) takes the neck or the head. The library's bottles, ray-cast from the executive's survey
view as the offline evaluator does, at the bench's tuning seed 3 (poses where today's planner gives
no sound grasp from the first view), judged on the true mesh.
"""

from __future__ import annotations

import pytest

from tests.planner.test_first_view_tall_objects import first_view
from zgrasp.bench.offline import Evaluator, _judge
from zgrasp.services.planner.multi_approach import plan_multi_approach

FIRST_VIEWS = [("spray_bottle", 1), ("spray_bottle", 4), ("beer_bottle", 5)]


@pytest.fixture(scope="module")
def evaluator() -> Evaluator:
    return Evaluator()


def first_view_verdict(evaluator: Evaluator, name: str, pose: int, slab_m: float, **overrides) -> tuple[str, str]:
    """(the best grasp's approach or the plan's kind, its verdict on the true mesh)."""
    points, T, _, truth = first_view(evaluator, name, pose)
    params = evaluator.planner_params.model_copy(update={"approach_top_slab_m": slab_m, **overrides})
    result = plan_multi_approach(points, T, params, 0, 0)
    if result.kind != "grasp":
        return result.kind, ""
    best = result.ranked_grasps[0]
    return best.approach, _judge(evaluator, best, truth).verdict


@pytest.mark.parametrize(("name", "pose"), FIRST_VIEWS)
def test_the_first_view_grasps_the_top_of_a_bottle_soundly(evaluator, name, pose):
    approach, verdict = first_view_verdict(evaluator, name, pose, evaluator.planner_params.approach_top_slab_m)
    assert approach.startswith("down_top") and verdict == "sound", (approach, verdict)


@pytest.mark.parametrize(("name", "pose"), FIRST_VIEWS)
def test_over_the_whole_object_the_same_first_view_gives_no_sound_grasp(evaluator, name, pose):
    """Without the top slab (and without what came later: the straight-down approaches' turned axes,
    which find a spray bottle's head at pose 1 over the whole object too, and 16-voxel normals, with
    which the beer bottle at pose 5 is grasped soundly by its body, and the pads' patch on the modelled
    surface, with which the spray bottle at pose 4 is)."""
    assert first_view_verdict(evaluator, name, pose, 0.0, approach_down_turns_rad=(), normal_neighbours=8,
                              friction_patch_weight=0.0)[1] != "sound"
