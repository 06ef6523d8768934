"""The level approach on a tall bottle seen from the executive's survey view, ray-cast as the
offline evaluator does and judged on the true mesh.

From above the line of sight, the near side of a standing bottle lies a radius / cos(elevation)
in front of its contacts, deeper than the palm allows: every approach between the line of sight
and straight down puts the palm into the bottle. Level with the table it is one radius: the first
view gives a sound grasp (with ``approach_level`` off the planner asks for another view).
"""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.bench.episodes import episode_seed
from zgrasp.bench.grasp_check import TrueObject
from zgrasp.bench.offline import Evaluator, _judge


@pytest.fixture(scope="module")
def evaluator() -> Evaluator:
    return Evaluator()


def first_view(ev: Evaluator, name: str, pose: int):
    seed = episode_seed(0, name, pose)
    spec, T_object, world = ev.place(name, seed)
    points, T = ev.cloud([*ev.table_meshes(), world], ev.survey_pose(), seed, 0)
    return points, T, TrueObject.from_mesh(spec.visual_mesh(), T_object, 5000, seed=1)


@pytest.mark.parametrize("pose", [0, 2, 3])
def test_a_standing_bottle_is_grasped_level_from_the_first_view(evaluator, pose):
    points, T, truth = first_view(evaluator, "water_bottle", pose)
    plan = evaluator.planners["multi_approach"]
    params = evaluator.planner_params.model_copy(update={"approach_top_slab_m": 0.0})   # the level approach alone
    without = plan(points, T, params.model_copy(update={"approach_level": False}), 0, 0)
    assert without.kind == "next_view", without.reason
    result = plan(points, T, params, 0, 0)
    assert result.kind == "grasp", result.reason
    best = result.ranked_grasps[0]
    assert best.approach.startswith("level")
    assert abs(best.T_world_tcp[:3, 2] @ np.array([0.0, 0.0, 1.0])) < 0.05     # the approach is level
    verdict = _judge(evaluator, best, truth)
    assert verdict.sound, verdict.detail
