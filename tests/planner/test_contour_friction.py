"""The pads closed onto a contour (``antipodal.contour_friction``) against plane geometry worked out
by hand, and the last-view fallback of the default planner on a ray-cast scene."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.services.planner.antipodal import contour_friction, hand_turns, pad_contacts_2d, segment_hits
from zgrasp.services.planner.registry import get_planner

from . import shapes as P
from .conftest import render

X = np.array([1.0, 0.0])


def ring(vertices) -> np.ndarray:
    """(E, 2, 2) segments of the closed polygon through ``vertices`` (m)."""
    v = np.asarray(vertices, float)
    return np.stack([v, np.roll(v, -1, axis=0)], axis=1)


def trapezoid(half_bottom: float, half_top: float, height: float) -> np.ndarray:
    """Symmetric about y: the left and right sides lean in by atan((bottom - top) / height)."""
    return ring([(-half_bottom, -height / 2), (half_bottom, -height / 2), (half_top, height / 2),
                 (-half_top, height / 2)])


def test_segment_hits_finds_the_nearest_crossing():
    square = ring([(-0.02, -0.02), (0.02, -0.02), (0.02, 0.02), (-0.02, 0.02)])
    dist, hit = segment_hits(np.array([[-0.05, 0.0], [-0.05, 0.03]]), X, square)
    assert dist[0] == pytest.approx(0.03) and hit[0] == 3          # the left side, x = -0.02
    assert not np.isfinite(dist[1]) and hit[1] == -1                # passes above the square


def test_parallel_sides_need_no_friction(params):
    square = ring([(-0.025, -0.03), (0.025, -0.03), (0.025, 0.03), (-0.025, 0.03)])
    assert contour_friction(square, np.zeros(2), X, 0.08, params) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("lean_deg", [10.0, 20.0, 30.0])
def test_leaning_sides_need_tan_of_their_lean(params, lean_deg):
    height = 0.06
    shape = trapezoid(0.03, 0.03 - height * np.tan(np.radians(lean_deg)), height)
    assert contour_friction(shape, np.zeros(2), X, 0.08, params) == pytest.approx(np.tan(np.radians(lean_deg)), rel=1e-6)


def test_a_pad_resting_on_a_corner_feels_the_mean_of_its_faces(params):
    """A roof-shaped side (two edges meeting in a corner at the pad's middle) against a flat pad:
    the patch spans both faces equally, so the contact normal is the pad's own (as a corner on a
    flat pad is); step F's line fit would see the same, a blunt side."""
    corner = ring([(-0.02, -0.03), (0.02, -0.03), (0.02, 0.03), (-0.02, 0.03), (-0.03, 0.0)])
    points, normals, touches = pad_contacts_2d(corner, np.zeros(2), X[None], np.array([0.08]),
                                               params.gripper.pad_width_m, params.contact_band_m, params.contact_rays)
    assert touches[0, 0]
    point, normal = points[0, 0], normals[0, 0]                    # the pad at -closing
    assert -0.03 < point[0] < -0.03 + params.contact_band_m and abs(point[1]) < 1e-9   # within the band of the corner
    # the one ray that meets the corner itself counts for one face: the mean leans by a ray's share
    share = 1.0 / (params.contact_rays // 2 + 1)
    assert normal[0] < 0 and abs(np.arctan2(normal[1], -normal[0])) <= np.arctan(share / 3) + 1e-9   # faces lean 1:3


def test_a_side_the_pad_touches_only_at_one_end_tilts_the_contact_line(params):
    """Parallel sides, but the left one steps in halfway along the pad: the pad rests on the outer
    half only, so the contact line leans and the grasp needs friction although step F's fitted
    side lines are nearly parallel."""
    stepped = ring([(-0.025, -0.03), (0.025, -0.03), (0.025, 0.03), (-0.02, 0.03), (-0.02, 0.0), (-0.025, 0.0)])
    mu = contour_friction(stepped, np.zeros(2), X, 0.08, params)
    quarter = params.gripper.pad_width_m / 4          # the left patch's centroid sits a quarter pad off-centre
    left_to_right = np.array([0.05, quarter])         # the right patch spans the whole pad: centroid on the axis
    assert mu == pytest.approx(abs(left_to_right[1] / left_to_right[0]), rel=0.05)


def test_a_pad_that_closes_on_nothing_needs_infinite_friction(params):
    far = ring([(0.1, -0.01), (0.12, -0.01), (0.12, 0.01), (0.1, 0.01)])
    assert contour_friction(far, np.zeros(2), X, 0.08, params) == np.inf


def test_on_the_last_view_a_slippery_grasp_beats_none(params, spec):
    """With a friction limit nothing meets, the first view asks for another one and the last view
    returns the grasps refused for friction, least first, and says so (the paper's planner and the
    default planner before this change gave no grasp there)."""
    scene, cam = P.short_can_scene()
    points, T = render(scene, cam)
    strict = params.model_copy(update={"max_friction_mu": 1e-6, "paper_frame_max_friction_mu": 1e-6})
    planner = get_planner("multi_approach")
    assert planner(points, T, strict, 0, 0).kind == "next_view"
    last = planner(points, T, strict, strict.max_views - 1, 0)
    assert last.kind == "grasp", last.reason
    assert last.reason.startswith("last view, no sound grasp")
    needed = [g.score_parts["friction"] for g in last.ranked_grasps]
    assert needed == sorted(needed) and needed[0] > 0


def test_turning_the_hand_squares_it_to_parallel_sides(params):
    """Closing 0.18 rad off a square's face normal, the pads rest on opposite corners of their
    patches and need friction; one of the tried turns brings the closing back along the normal."""
    square = ring([(-0.025, -0.03), (0.025, -0.03), (0.025, 0.03), (-0.025, 0.03)])
    off = params.contact_yaw_offsets_rad[-1]
    skew = np.array([np.cos(off), np.sin(off)])
    assert contour_friction(square, np.zeros(2), skew, 0.07, params) > 0.05
    closing, opening, mu = hand_turns(square, np.zeros(2), skew, 0.07, params).least()
    np.testing.assert_allclose(closing, X, atol=1e-9)
    assert mu == pytest.approx(0.0, abs=1e-9)
    assert opening == pytest.approx(min(0.07 / np.cos(off), params.max_opening_m))
