"""The far side of a round object seen from above (issue 8, the hidden back).

An egg seen from 50 degrees above, 0.7 m away, shows its top and its near side; its far side bulges below the
top, out of sight. The modelled back used to end at the footprint of the observed points (and a
line across the view just beyond them), well inside that bulge, so a grasp from above brought the
far finger down into it. With the observed points turned half a turn about the vertical through
the top's centre (``hidden_back_turned_top_band_m``) both bounds reach most of the way to the far
side, and the hand opens around it. Ray-cast scenes, judged on the true mesh (``shapes``): of 24
views (0.6 and 0.7 m away, 45-55 degrees up, four azimuths) the hand entered the egg in 3
before, in none after; the tests take those 3.

The top's centre was the mean of the points near the highest; the camera samples the part of the
top it faces more densely, so that mean leans toward it and the turned far side falls short. It is
now the middle of the top band's extent (``hidden_back_top_trim_share``), which is a
point-symmetric top's centre.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from zgrasp.services.planner.hidden_back import hidden_back, horizontal_view_direction, top_centre, turned_about_top
from zgrasp.services.planner.multi_approach import MultiApproachPlanner

from . import scenes as S
from . import shapes as P
from .conftest import TABLE_HEIGHT as TH
from .conftest import render

UP = np.array([0.0, 0.0, 1.0])
EGG_RADIUS_M, EGG_HEIGHT_M = 0.035, 0.08


def egg(radius_m: float = EGG_RADIUS_M, height_m: float = EGG_HEIGHT_M, skew: float = 0.8):
    """A solid of revolution, pointed at the top and widest below its middle (``skew`` < 1)."""
    t = np.linspace(0.0, 1.0, 40)
    profile = np.column_stack([radius_m * np.sin(np.pi * t ** skew), height_m * t])
    profile[[0, -1], 0] = 0.0
    return S.revolved(profile)


def egg_view(azimuth_deg: float):
    scene = S.Scene([S.on_table(egg(), TH)], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + EGG_HEIGHT_M / 2), 0.7, 50, azimuth_deg), seed=1)
    return scene, points, T


def test_turning_about_the_top_is_a_half_turn_about_the_vertical_through_the_tops_centre():
    points = np.array([[0.0, 0.0, 1.0], [0.2, 0.0, 1.0], [1.0, 0.5, 0.2], [0.4, -1.0, 0.0]])
    turned = turned_about_top(points, UP, 0.05)          # the top: the first two, centred at (0.1, 0)
    assert np.allclose(turned, [[0.2, 0.0, 1.0], [0.0, 0.0, 1.0], [-0.8, -0.5, 0.2], [-0.2, 1.0, 0.0]])


def test_the_tops_centre_is_the_middle_of_its_extent_not_the_mean_of_its_points():
    # the top band: three points crowded at one end, one at the other; one point lower down
    points = np.array([[0.0, 0.0, 1.0], [0.01, 0.0, 1.0], [0.01, 0.0, 0.99], [0.04, 0.02, 1.0], [0.5, 0.5, 0.0]])
    assert np.allclose(top_centre(points, UP, 0.05, None), [0.015, 0.005, 0.9975])
    assert np.allclose(top_centre(points, UP, 0.05, 0.0), [0.02, 0.01, 0.9975])
    assert np.allclose(turned_about_top(points, UP, 0.05, 0.0)[0], [0.04, 0.02, 1.0])


def back_reach(scene, points, T, params):
    """(how far the object's true far side lies along the view across the table, m; and
    ``reach(turned_top_band_m, top_trim_share)``: how far the modelled back gets that way, m)."""
    planner = MultiApproachPlanner(points, T, params, 0, 0)
    planner.segment()
    seen, table = planner.trace.object_world, planner.trace.table_world
    sources = seen[::max(1, len(seen) // params.hidden_back_max_points)]
    away = horizontal_view_direction(T[:3, 3], seen.mean(axis=0), table.normal)

    def reach(turned_top_band_m, top_trim_share=None):
        back = hidden_back(sources, T[:3, 3], table, params.hidden_back_depth_m, params.hidden_back_samples,
                           params.hidden_back_margin_share, params.hidden_back_footprint_margin_m, turned_top_band_m,
                           top_trim_share)
        return float(np.max(back @ away))

    return float(np.max(np.asarray(scene.objects[0].vertices) @ away)), reach


@pytest.mark.parametrize("azimuth_deg", [0, 50, 130])
def test_the_back_of_a_ball_turned_about_the_middle_of_its_top_reaches_farther(params, azimuth_deg):
    radius_m = 0.04
    scene = S.Scene([S.on_table(trimesh.creation.icosphere(4, radius_m), TH)], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + radius_m), 0.6, 45, azimuth_deg), seed=2)
    far_side, reach = back_reach(scene, points, T, params)
    before = far_side - reach(params.hidden_back_turned_top_band_m, None)
    after = far_side - reach(params.hidden_back_turned_top_band_m, params.hidden_back_top_trim_share)
    assert before > 0.01                       # the mean-centred far side: over a centimetre short
    assert after < before - 0.003


@pytest.mark.parametrize("azimuth_deg", [0, 60])
def test_the_back_of_an_egg_seen_from_above_reaches_toward_its_far_side(params, azimuth_deg):
    scene, points, T = egg_view(azimuth_deg)
    far_side, reach = back_reach(scene, points, T, params)
    assert reach(None) < far_side - 0.012                                   # a third of the egg missing
    assert reach(params.hidden_back_turned_top_band_m) > far_side - 0.008


@pytest.mark.parametrize("azimuth_deg", [0, 60, 90])
def test_an_egg_seen_from_above_is_grasped_without_the_hand_entering_it(params, spec, azimuth_deg):
    scene, points, T = egg_view(azimuth_deg)
    # before: neither the turned bound nor the far pad's slack nor the pads' patch on the modelled
    # surface (which came later and avoid the bulge too)
    P.assert_the_hand_no_longer_enters(scene, spec, points, T, params, params.model_copy(
        update={"hidden_back_turned_top_band_m": None, "far_pad_slack_share": 0.0, "friction_patch_weight": 0.0}))
