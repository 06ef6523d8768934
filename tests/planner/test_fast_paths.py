"""The planner's fast paths give what the plain definitions give: the contact share of a side by order
statistic against numpy's interpolated quantile; a hull turned with its axes against the hull drawn
afresh in the turned axes; the small-array median and cross product against numpy's, to the last
bit; step D's alpha shape on Triangle's Delaunay triangulation against Qhull's (scipy's), on noisy
and on exact grids, where many points share a circle; surface normals asked again (kept per point)
against normals fitted afresh; the hand's turns in one batch against each pose on its own; the rays'
first crossings against the plain formula ray by ray; the footprint's convex hull of the points
outside the inner octagon against Qhull's of every point."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull, Delaunay, QhullError

from zgrasp.services.planner.antipodal import (
    NormalField,
    contour_friction,
    hand_turns,
    outermost,
    segment_hits,
)
from zgrasp.services.planner.arrays import column_median, cross3, median
from zgrasp.services.planner.contour import alpha_shape, boundary_band, boundary_edges, circumradii, concave_hull, turned_contour
from zgrasp.services.planner.hidden_back import beyond_inner_octagon, footprint_hull

coordinates = st.lists(st.floats(-0.25, 0.25, allow_nan=False), min_size=1, max_size=60)


@settings(max_examples=300, deadline=None)
@given(values=coordinates, share=st.floats(0.01, 1.0), sign=st.sampled_from([-1.0, 1.0]),
       rounded=st.booleans())
def test_outermost_is_the_quantile_share(values, share, sign, rounded):
    x = np.round(np.array(values), 2) if rounded else np.array(values)   # rounded: many ties
    position = (len(x) - 1) * (1.0 - share)
    # within rounding of an order statistic numpy's interpolated quantile may land on either side of it
    assume(abs(position - round(position)) > 1e-6 or position == round(position))
    expected = [Fraction(k) >= exact_quantile(sign * x, position) for k in sign * x]
    np.testing.assert_array_equal(outermost(x, share, sign), expected)


def exact_quantile(keys: np.ndarray, position: float) -> Fraction:
    """numpy's linearly interpolated quantile at order-statistic ``position``, in exact arithmetic:
    between two values a few ulps apart numpy's own rounds onto one of them (found with values
    0 and 5e-324), so it cannot be the reference."""
    ordered = sorted(Fraction(k) for k in keys)
    below = int(np.floor(position))
    above = min(below + 1, len(ordered) - 1)
    t = Fraction(position) - below
    return ordered[below] + t * (ordered[above] - ordered[below])


@pytest.mark.parametrize("seed", range(3))
def test_turned_contour_matches_the_hull_drawn_in_the_turned_axes(params, seed):
    """The ``_across`` twin of an approach reuses its hull turned 90 degrees: it must bound the same
    figure as the hull computed afresh in the turned axes, to within a grid cell."""
    rng = np.random.default_rng(seed)
    radii = rng.uniform(0.02, 0.06, 2)
    angle, r = rng.uniform(0, 2 * np.pi, 6000), np.sqrt(rng.uniform(0, 1, 6000))
    xy = np.column_stack([radii[0] * r * np.cos(angle), radii[1] * r * np.sin(angle)])
    bump = rng.uniform(0, 0.02, (1500, 2)) + radii * 0.6      # off-centre: no mirror symmetry to hide a wrong turn
    xy = np.concatenate([xy, bump])
    quarter = np.array([[0.0, 1.0], [-1.0, 0.0]])          # the twin's axes: x' = y, y' = -x
    hull = lambda pts: concave_hull(pts, params.hull_cell_m, params.hull_alpha_m, params.hull_band_cells)  # noqa: E731
    turned = turned_contour(hull(xy), quarter)
    fresh = hull(xy @ quarter.T)
    for a, b in ((turned, fresh), (fresh, turned)):      # every vertex of each lies near the other's
        gaps = np.linalg.norm(a.vertices[:, None] - b.vertices[None], axis=2).min(axis=1)
        assert gaps.max() <= 2 * params.hull_cell_m
    np.testing.assert_allclose(turned.vertices.min(axis=0), fresh.vertices.min(axis=0), atol=params.hull_cell_m)


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), shape=st.tuples(st.integers(1, 30), st.integers(1, 30)),
       fill=st.floats(0.3, 0.95), band=st.integers(1, 4))
def test_boundary_band_is_scipys_erosion_and_neighbour_count(seed, shape, fill, band):
    """The numpy boundary band against scipy.ndimage's 3x3 binary erosion and neighbour convolution."""
    from scipy import ndimage

    grid = np.random.default_rng(seed).random(shape) < fill
    square = np.ones((3, 3), np.uint8)
    interior = ndimage.binary_erosion(grid, structure=square, iterations=band, border_value=0)
    lonely = grid & ((ndimage.convolve(grid.astype(np.uint8), square, mode="constant") - grid) == 0)
    ours_band, ours_lonely = boundary_band(grid, band)
    np.testing.assert_array_equal(ours_band, grid & ~interior)
    np.testing.assert_array_equal(ours_lonely, lonely)


finite = st.floats(-1e3, 1e3, allow_nan=False, allow_subnormal=False)


@settings(max_examples=300, deadline=None)
@given(values=st.lists(st.one_of(finite, st.just(np.nan)), min_size=0, max_size=40), rounded=st.booleans())
def test_median_is_numpys_to_the_last_bit(values, rounded):
    x = np.round(np.array(values, float), 1) if rounded else np.array(values, float)   # rounded: ties
    expected = float(np.median(x)) if len(x) else np.nan
    assert np.array_equal(median(x), expected, equal_nan=True)
    if len(x):
        columns = np.column_stack([x, x[::-1], -x])
        np.testing.assert_array_equal(column_median(columns), np.median(columns, axis=0))


@settings(max_examples=200, deadline=None)
@given(a=st.lists(finite, min_size=3, max_size=3), b=st.lists(finite, min_size=3, max_size=3))
def test_cross3_is_numpys_to_the_last_bit(a, b):
    np.testing.assert_array_equal(cross3(np.array(a), np.array(b)), np.cross(a, b))


def test_normals_asked_again_are_the_ones_fitted_afresh():
    """Each query point's normal is its own: asked in any batch, order or repetition, and again
    after the field has kept it, it is what a fresh field fits for that point alone."""
    rng = np.random.default_rng(4)
    angle, z = rng.uniform(0, 2 * np.pi, 2000), rng.uniform(0, 0.1, 2000)
    voxels = np.column_stack([0.03 * np.cos(angle), 0.03 * np.sin(angle), z]) + rng.normal(0, 3e-4, (2000, 3))
    queries = voxels[rng.choice(len(voxels), 60, replace=False)]
    field = NormalField(voxels, 8)
    first = field.normals_at(queries[:40])
    again = field.normals_at(np.concatenate([queries[30:], queries[:10], queries[35:36]]))
    for normals, points in ((first, queries[:40]), (again, np.concatenate([queries[30:], queries[:10], queries[35:36]]))):
        for n, q in zip(normals, points):
            np.testing.assert_array_equal(n, NormalField(voxels, 8).normals_at(q[None])[0])
    radial = queries[:40, :2] / np.linalg.norm(queries[:40, :2], axis=1, keepdims=True)
    assert np.median(np.abs(np.sum(first[:, :2] * radial, axis=1))) > 0.95   # a cylinder's normals point out


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), opening=st.floats(0.03, 0.085), yaw=st.floats(-np.pi, np.pi))
def test_the_hands_turns_in_one_batch_are_each_pose_on_its_own(params, seed, opening, yaw):
    rng = np.random.default_rng(seed)
    corners = rng.uniform(0.01, 0.04, 7) * np.exp(1j * np.sort(rng.uniform(0, 2 * np.pi, 7)))
    v = np.column_stack([corners.real, corners.imag])
    segments = np.stack([v, np.roll(v, -1, axis=0)], axis=1)
    centre, closing = rng.uniform(-0.005, 0.005, 2), np.array([np.cos(yaw), np.sin(yaw)])
    turns = hand_turns(segments, centre, closing, opening, params)
    assert turns.unturned_mu == contour_friction(segments, centre, closing, opening, params) or (
        np.isinf(turns.unturned_mu) and np.isinf(contour_friction(segments, centre, closing, opening, params)))
    for k in range(len(turns.mu)):
        alone = contour_friction(segments, centre, turns.closings[k], float(turns.openings_m[k]), params)
        assert turns.mu[k] == alone or (np.isinf(turns.mu[k]) and np.isinf(alone))
    best_closing, best_opening, best_mu = hand_turns(segments, centre, closing, opening, params).least()
    assert best_mu == np.min(turns.mu) and best_opening == turns.openings_m[int(np.argmin(turns.mu))]
    np.testing.assert_array_equal(best_closing, turns.closings[int(np.argmin(turns.mu))])


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), rays=st.integers(1, 12), edges=st.integers(0, 10))
def test_first_crossings_are_the_plain_formula_ray_by_ray(seed, rays, edges):
    rng = np.random.default_rng(seed)
    origins, segments = rng.uniform(-0.05, 0.05, (rays, 2)), rng.uniform(-0.05, 0.05, (edges, 2, 2))
    angle = rng.uniform(0, 2 * np.pi, rays)
    directions = np.column_stack([np.cos(angle), np.sin(angle)])
    dist, hit = segment_hits(origins, directions, segments)
    for r, ((ox, oy), (dx, dy)) in enumerate(zip(origins.tolist(), directions.tolist())):
        best, first = np.inf, -1
        for e, ((ax, ay), (bx, by)) in enumerate(segments.tolist()):
            ex, ey = bx - ax, by - ay
            denom = dx * ey - dy * ex
            if abs(denom) <= 1e-12:
                continue
            sx, sy = ax - ox, ay - oy
            t, u = (sx * ey - sy * ex) * (1.0 / denom), (sx * dy - sy * dx) * (1.0 / denom)
            if 0.0 <= u <= 1.0 and t >= 0.0 and t < best:
                best, first = t, e
        assert dist[r] == best and hit[r] == first


def qhull_alpha_shape(points2d: np.ndarray, alpha_m: float) -> tuple[np.ndarray, int]:
    """The alpha shape on scipy's (Qhull's) Delaunay triangulation: what step D computed before."""
    triangles = Delaunay(points2d).simplices
    kept = triangles[circumradii(points2d, triangles) <= alpha_m]
    return boundary_edges(kept), len(kept)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), noise_m=st.sampled_from([0.0, 1e-4, 5e-4]), holes=st.integers(0, 6))
@example(seed=406122001, noise_m=0.0, holes=2)
def test_alpha_shape_is_qhulls_on_grids(seed, noise_m, holes):
    rng = np.random.default_rng(seed)
    cells = np.stack(np.meshgrid(np.arange(24), np.arange(18), indexing="ij"), axis=-1).reshape(-1, 2)
    keep = np.ones(len(cells), bool)
    for centre in rng.integers(0, 24, (holes, 2)):    # concavities and holes in the grid
        keep &= np.linalg.norm(cells - centre, axis=1) > rng.uniform(1.0, 5.0)
    points = cells[keep] * 0.003 + rng.normal(0.0, noise_m, (int(keep.sum()), 2)) if noise_m else cells[keep] * 0.003
    assume(len(points) >= 3)
    # alpha a hair above 3 cells: on an exact grid a circle of 3 cells' radius passes through grid points, and
    # whether such a triangle's circumradius (3 cells, rounded) passes alpha == 3 cells is decided by rounding,
    # which the two triangulations' triangles do differently (seed 406122001, two holes: 626 vs 628 kept)
    alpha_m = 0.009 * (1.0 + 1e-6)
    edges, kept = alpha_shape(points, alpha_m)
    expected_edges, expected_kept = qhull_alpha_shape(points, alpha_m)
    np.testing.assert_array_equal(edges, expected_edges)
    assert kept == expected_kept


def test_alpha_shape_of_no_area_is_empty():
    for points in (np.zeros((0, 2)), np.array([[0.0, 0.0], [0.01, 0.0]]), np.array([[0.0, 0.0], [0.01, 0.01], [0.02, 0.02]])):
        edges, kept = alpha_shape(points, 0.009)
        assert edges.shape == (0, 2) and kept == 0


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(3, 3000), shape=st.sampled_from(["disc", "grid", "line", "few"]))
def test_the_footprints_hull_after_the_octagon_filter_is_qhulls_of_every_point(seed, n, shape):
    rng = np.random.default_rng(seed)
    if shape == "disc":
        points = rng.normal(0.0, 0.03, (n, 2)) + rng.uniform(-1.0, 1.0, 2)
    elif shape == "grid":                       # many points on the hull's edges and at the octagon's corners
        points = rng.integers(0, 12, (n, 2)) * 0.003
    elif shape == "line":
        points = np.outer(rng.uniform(0.0, 0.1, n), [0.6, 0.8])
    else:
        points = rng.uniform(-0.05, 0.05, (min(n, 4), 2))
    kept = beyond_inner_octagon(points)
    hull = footprint_hull(points)
    try:
        expected = ConvexHull(points)
    except QhullError:
        assert hull is None
        return
    assert hull is not None
    assert {tuple(p) for p in hull.points[hull.vertices]} == {tuple(p) for p in points[expected.vertices]}
    assert kept.sum() <= len(points) and kept[expected.vertices].all()
