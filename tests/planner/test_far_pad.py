"""The far pad opened wider (issue 8, the hidden back).

Seen from 30-40 degrees up, a flattened ball's far side ends beyond the back the model gives it, so
a grasp closing along the view brought the far finger down into it. With the opening's slack given
to the far pad (``far_pad_slack_share``), the near pad where it was, the hand opens around it.
Ray-cast ellipsoids judged on the true mesh (``shapes``): of 32 views (four ellipsoids 56-82 mm
across, two yaws, 30 and 40 degrees up, two azimuths, 0.55 m away) the hand entered
the object in 6 before, in none after; the tests take three of those 6.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from zgrasp.services.planner.grasp_pose import GraspGeometry, opened_toward_far_side

from . import scenes as S
from . import shapes as P
from .conftest import TABLE_HEIGHT as TH
from .conftest import render


def pads(g: GraspGeometry) -> tuple[np.ndarray, np.ndarray]:
    return g.centre_xy - 0.5 * g.opening_m * g.closing_xy, g.centre_xy + 0.5 * g.opening_m * g.closing_xy


@pytest.mark.parametrize("along", [1.0, 0.5, -1.0])
def test_only_the_far_pad_moves_by_its_share_of_the_slack(along):
    g = GraspGeometry(np.array([0.01, -0.02]), np.array([0.6, 0.8]), 0.05, 0.052, 0.064)
    wider = opened_toward_far_side(g, along, 0.085, 0.5)
    extra = 0.5 * (0.085 - 0.064) * abs(along)
    assert wider.opening_m == pytest.approx(0.064 + extra)
    (near_before, far_before), (near, far) = pads(g), pads(wider)
    if along < 0:                                          # the far side is at -closing
        (near_before, far_before), (near, far) = (far_before, near_before), (far, near)
    np.testing.assert_allclose(near, near_before, atol=1e-12)
    assert np.linalg.norm(far - far_before) == pytest.approx(extra)
    assert opened_toward_far_side(g, 0.0, 0.085, 0.5) is None
    assert opened_toward_far_side(g, along, 0.085, 0.0) is None


def ellipsoid(semi_axes_m) -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(4, 1.0)
    mesh.apply_scale(semi_axes_m)
    return mesh


@pytest.mark.parametrize("semi_axes_m, yaw_rad, elevation_deg, azimuth_deg", [
    ((0.040, 0.036, 0.030), 0.0, 40, 40),
    ((0.041, 0.030, 0.028), 0.0, 40, 0),
    ((0.041, 0.030, 0.028), 0.8, 30, 40),
])
def test_a_flattened_ball_seen_from_low_is_grasped_without_the_far_finger_in_it(params, spec, semi_axes_m, yaw_rad,
                                                                                elevation_deg, azimuth_deg):
    scene = S.Scene([S.on_table(ellipsoid(semi_axes_m), TH, yaw_rad=yaw_rad)], TH)
    view = S.orbit_pose((0, 0, TH + semi_axes_m[2]), 0.55, elevation_deg, azimuth_deg)
    points, T = render(scene, view, seed=1)
    # before: no slack, and the top's centre the mean of its points (hidden_back_top_trim_share came later:
    # on the first of these views it alone keeps the far finger out)
    P.assert_the_hand_no_longer_enters(scene, spec, points, T, params, params.model_copy(
        update={"far_pad_slack_share": 0.0, "hidden_back_top_trim_share": None}))
