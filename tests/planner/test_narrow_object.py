"""Objects narrower than the pad (``multi_approach.rectangle_width_m``): a box 13 x 12 mm and a
puck 13 mm across, 20 mm tall, each turned three ways on the table and seen from three elevations,
ray-cast and judged on the true mesh. Step F's rectangle spans the pad's width (22 mm) of graspable
scan lines, so an object narrower than that along Y has none in any frame: every view asks for
another. With one rectangle over all its lines (the pads overhang it at both ends) most first views
give a grasp (7 and 6 of 9), and at least two of them are sound (4 and 6 on this machine: the
friction estimates are coarse on so small an object)."""

from __future__ import annotations

import pytest

from . import scenes as S
from . import shapes as P
from .conftest import render

VIEWS = [(yaw, elevation) for yaw in (0.0, 0.4, 0.9) for elevation in (35, 50, 65)]
SMALL = {"box": lambda: S.box((0.013, 0.012, 0.02)), "puck": lambda: S.cylinder(0.0065, 0.02)}


@pytest.mark.parametrize("kind", sorted(SMALL))
def test_an_object_narrower_than_the_pad_is_grasped_from_the_first_view(params, spec, kind):
    if P.PLANNER != "multi_approach":
        pytest.skip("the narrow-object rectangle is the default planner's")
    without = params.model_copy(update={"narrow_object_min_width_m": 0.05})   # wider than the object: off
    sound, grasped_without = 0, 0
    for yaw, elevation in VIEWS:
        scene = S.Scene([S.on_table(SMALL[kind](), P.TH, yaw_rad=yaw)], P.TH)
        points, T = render(scene, S.orbit_pose((0, 0, P.TH + 0.012), 0.45, elevation, 10))
        result = P.plan(points, T, params)
        sound += result.kind == "grasp" and not P.grasp_problems(result.grasp, scene, spec, result, points)
        grasped_without += P.plan(points, T, without).kind == "grasp"
    assert grasped_without == 0
    assert sound >= 2, f"{sound} of {len(VIEWS)} first views sound"
