"""The back of an object seen from below its top (issue 8, the hidden back).

A camera lower than an object's top sees no top face: the observed points are the front alone, so
their extent along the view and their footprint on the table, which bound the modelled back by
symmetry, say nothing of how deep the object is. A 66 mm deep box seen from 10 degrees up had a
back 15 mm behind its front. With the sensor no higher than the highest observed point
(``hidden_back_top_unseen_margin_m``), those bounds are dropped and the back is the occlusion
shadow alone (``hidden_back_depth_m`` along each ray).
"""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.services.planner.hidden_back import horizontal_view_direction
from zgrasp.services.planner.multi_approach import MultiApproachPlanner

from . import scenes as S
from .conftest import TABLE_HEIGHT as TH
from .conftest import render

BOX_M = (0.066, 0.19, 0.28)


def back_shortfall(params, elevation_deg: float, azimuth_deg: float) -> float:
    """How far (m) the modelled back of the box ends short of its true far side, along the view
    across the table, seen from ``elevation_deg`` up at 0.6 m."""
    scene = S.Scene([S.on_table(S.box(BOX_M), TH)], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + BOX_M[2] / 2), 0.6, elevation_deg, azimuth_deg), seed=0)
    planner = MultiApproachPlanner(points, T, params, 0, 0)
    planner.run()
    away = horizontal_view_direction(T[:3, 3], planner.trace.object_world.mean(axis=0), np.array([0.0, 0.0, 1.0]))
    return float(np.max(scene.objects[0].vertices @ away) - np.max(planner.back @ away))


@pytest.mark.parametrize("azimuth_deg", [90, 100, 120])
def test_the_back_of_a_box_seen_from_below_its_top_reaches_toward_its_far_side(params, azimuth_deg):
    bounded = params.model_copy(update={"hidden_back_top_unseen_margin_m": None})
    before, after = back_shortfall(bounded, 10, azimuth_deg), back_shortfall(params, 10, azimuth_deg)
    assert before > 0.015                      # the back ends near the front (58 mm short face-on)
    assert after < 0.012 and after < before - 0.012    # the shadow's 50 mm along each ray


def test_a_box_whose_top_is_seen_keeps_the_symmetry_bounds(params):
    bounded = params.model_copy(update={"hidden_back_top_unseen_margin_m": None})
    assert back_shortfall(params, 35, 90) == back_shortfall(bounded, 35, 90)
