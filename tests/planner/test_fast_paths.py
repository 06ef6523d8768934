"""The planner's fast paths give what the plain definitions give: the contact share of a side by
order statistic against numpy's interpolated quantile; a hull turned with its axes against the hull
drawn afresh in the turned axes."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from zgrasp.services.planner.antipodal import outermost
from zgrasp.services.planner.contour import boundary_band, concave_hull, turned_contour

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
