"""A prism whose two parallel walls lie along neither principal axis (issue 8, more than one approach).

Seen from above, a prism's whole cross-section is its top face, but step F's rectangles find two
nearly parallel walls only when the scan runs across them. A rhombus's principal axes are its
diagonals, and closing along a diagonal puts both pads on corners. With the straight-down
approaches also scanned with their axes turned about the table normal
(``approach_down_turns_rad``), the hand closes across a pair of walls from the first view. Ray-cast
scenes, judged on the true mesh (``shapes``): of 36 views (rhombi with 50, 60 and 70 degree corners,
three yaws, 40 and 55 degrees up, two azimuths, 0.6 m away) the first view's plan was a sound grasp
in 27 before (7 asked for a second view, 2 grasps would slip) and in 35 after (the one left slips
both times); the tests take three of the 7.
"""

from __future__ import annotations

import numpy as np
import pytest

from . import scenes as S
from . import shapes as P
from .conftest import TABLE_HEIGHT as TH
from .conftest import render

HEIGHT_M = 0.09


@pytest.mark.parametrize("corner_deg, side_m, yaw_rad, elevation_deg, azimuth_deg", [
    (50, 0.07, 0.0, 55, 0),
    (70, 0.062, 0.0, 40, 0),
    (70, 0.062, 0.7, 40, 45),
])
def test_a_rhombus_prism_is_grasped_across_two_walls_from_the_first_view(params, spec, corner_deg, side_m, yaw_rad,
                                                                         elevation_deg, azimuth_deg):
    prism = S.prism(S.rhombus(side_m, np.radians(corner_deg)), HEIGHT_M)
    scene = S.Scene([S.on_table(prism, TH, yaw_rad=yaw_rad)], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + HEIGHT_M / 2), 0.6, elevation_deg, azimuth_deg), seed=1)
    # 8-voxel normals as before: with 16 the top slab alone finds a grasp on the third prism
    before = P.plan(points, T, params.model_copy(update={"approach_down_turns_rad": (), "normal_neighbours": 8}))
    assert before.kind == "next_view", before.reason
    result = P.plan(points, T, params)
    assert result.kind == "grasp", result.reason
    assert "_turn" in result.grasp.approach, result.grasp.approach
    problems = P.grasp_problems(result.grasp, scene, spec, result, points)
    assert not problems, problems
