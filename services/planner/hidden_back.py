"""A model of the object's back, which one view cannot see (for the ``multi_approach`` planner).

The camera sees the front of the object; its back is somewhere along each pixel's ray behind the
observed surface. The model counts as object the space behind each observed point along its ray
up to a depth, bounded by three facts:

- the occlusion shadow: at most ``hidden_back_depth_m`` behind the observed surface;
- symmetry: seen across the table, the back ends near where the observed front and top end: at
  most ``hidden_back_margin_share`` of the object's observed extent beyond its farthest observed
  point (a box whose top is seen has no back behind the top's far edge; a ball seen from 45
  degrees shows 85 % of its depth); and, seen from above, within ``hidden_back_footprint_margin_m``
  of the footprint the observed points cover on the table (the convex hull of their vertical
  projection): a box turned on the table ends at its top's far edge, which a line across the
  view through its farthest corner leaves as a wedge the pads cannot balance across. Both
  bounds also hold the observed points turned half a turn about the vertical through the
  observed top's centre: a ball, a blob or a bottle seen from above bulges as far on its far
  side, below the top the camera sees, as on its near side (without it the open hand came
  down into that bulge);
- the table's extent under the object: nothing of the object is below the table top.

An object stands on the table: when that back ends above the table everywhere (seen from nearly
straight above, a tall box shows its top and hardly any side), what holds it up is unseen, and the
collision check keeps the hand out of each observed point's shadow on down to the table too
(:func:`unseen_support`).

A tip a few pixels wide (a cone's apex) is all depth edge and grazing incidence, which the sensor
drops: the top's narrowing, carried on above the highest observed point, gives a column the
collision check keeps the hand out of (:func:`lost_tip`).

Seen from no higher than its top the object shows no top face, and its front alone says nothing of
its depth: the symmetry bounds are then dropped, and the shadow alone models the back.

The points of this model join the observed ones in every approach's XOY contour (so the hand
opens around the back too), in the centre-of-mass estimate and in the collision check. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from zgrasp.services.planner.collision import occlusion_shadow
from zgrasp.services.planner.plane import Plane

AREA_EPS_M2 = 1e-10   # a footprint with less area is a line or a point
OCTAGON_INSIDE_EPS = 1e-12   # relative to the points' squared extent: "strictly inside" beyond rounding
OCTAGON_DIRECTIONS = np.array([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1]], float)


def horizontal_view_direction(sensor_position: np.ndarray, centre: np.ndarray, up: np.ndarray) -> np.ndarray | None:
    """Unit direction, across the table normal ``up``, from the sensor toward ``centre`` (None: looking straight down)."""
    ray = centre - sensor_position
    ray = ray - (ray @ up) * up
    norm = float(np.linalg.norm(ray))
    return ray / norm if norm > 1e-6 else None


def table_plane_axes(up: np.ndarray) -> np.ndarray:
    """(3, 2) orthonormal axes spanning the plane normal to ``up`` (the table's own u, v)."""
    seed = np.eye(3)[int(np.argmin(np.abs(up)))]
    u = np.cross(up, seed)
    u /= np.linalg.norm(u)
    return np.column_stack([u, np.cross(up, u)])


def top_centre(points_world: np.ndarray, up: np.ndarray, top_band_m: float, trim_share: float | None) -> np.ndarray:
    """The observed top's centre (world, m): of the points within ``top_band_m`` of the highest,
    across the table (normal ``up``) the middle of their extent along each of the table's axes,
    ``trim_share`` of them cut off each end (stray returns); along ``up`` their mean. The camera
    samples the part of the top it faces more densely, so the band's mean leans toward it (on a
    ball seen from 45 degrees, by about a fifth of its radius), while the middle of a point-symmetric
    top's extent is its centre along any axis. ``trim_share`` None: the band's mean alone."""
    height = points_world @ up
    band = points_world[height >= height.max() - top_band_m]
    mean = band.mean(axis=0)
    if trim_share is None:
        return mean
    axes = table_plane_axes(up)
    lo, hi = np.quantile(band @ axes, [trim_share, 1.0 - trim_share], axis=0)
    return axes @ (0.5 * (lo + hi)) + (mean @ up) * up


def turned_about_top(points_world: np.ndarray, up: np.ndarray, top_band_m: float,
                     trim_share: float | None = None) -> np.ndarray:
    """``points_world`` turned half a turn about the vertical (``up``) through the observed top's
    centre (:func:`top_centre` of the points within ``top_band_m``, m, of the highest): the far side
    as the near side turned round, as on a box, a can, a ball or a bottle, whose plan is symmetric
    about its centre."""
    top = top_centre(points_world, up, top_band_m, trim_share)
    across = (points_world - top) - ((points_world - top) @ up)[:, None] * up
    return points_world - 2.0 * across


def inside_footprint(points_world: np.ndarray, seen_world: np.ndarray, up: np.ndarray, margin_m: float) -> np.ndarray:
    """Mask: which of ``points_world`` lie, seen straight down the table normal ``up``, within
    ``margin_m`` of the convex hull of the observed points' vertical projection (the footprint the
    camera saw: a box whose top is seen ends at the top's edges, however it is turned). All points
    count as inside when the footprint is degenerate (fewer than 3 points, or all on a line)."""
    axes = table_plane_axes(up)
    hull = footprint_hull(seen_world @ axes)
    if hull is None:
        return np.ones(len(points_world), bool)
    return within_hull(points_world @ axes, hull, margin_m)


def within_hull(points_2d: np.ndarray, hull: ConvexHull, margin_m: float) -> np.ndarray:
    """Mask: which of ``points_2d`` (N, 2) lie inside the 2D convex ``hull`` grown by ``margin_m`` (m)."""
    return np.all(points_2d @ hull.equations[:, :2].T + hull.equations[:, 2] <= margin_m, axis=1)


def beyond_inner_octagon(points_2d: np.ndarray) -> np.ndarray:
    """Mask of the ``points_2d`` (N, 2) not strictly inside the convex polygon through their extreme
    points along the eight directions 45 degrees apart (Akl and Toussaint 1978): a point strictly
    inside it is inside the convex hull, so never one of its vertices, and the hull of the others is
    the hull of all."""
    if len(points_2d) < 3:
        return np.ones(len(points_2d), bool)
    xy = np.ascontiguousarray(points_2d.T)                                       # (2, N): rows x and y
    corners = points_2d[np.argmax(OCTAGON_DIRECTIONS @ xy, axis=1)]             # counter-clockwise
    corners = corners[np.any(corners != np.roll(corners, 1, axis=0), axis=1)]   # a repeated corner once
    if len(corners) < 3:
        return np.ones(len(points_2d), bool)
    tolerance = OCTAGON_INSIDE_EPS * float(np.abs(points_2d).max()) ** 2
    inside = np.ones(len(points_2d), bool)
    for (cx, cy), (ex, ey) in zip(corners.tolist(), (np.roll(corners, -1, axis=0) - corners).tolist()):
        inside &= ex * xy[1] - ey * xy[0] > ex * cy - ey * cx + tolerance     # strictly left of the edge
    return ~inside


def footprint_hull(points_2d: np.ndarray) -> ConvexHull | None:
    """Convex hull of ``points_2d`` (N, 2: points projected on the table's axes; its ``points`` are
    those not strictly inside their :func:`beyond_inner_octagon` polygon); None when it is degenerate
    (fewer than 3 points, or all on a line)."""
    try:
        return ConvexHull(points_2d[beyond_inner_octagon(points_2d)])
    except (QhullError, ValueError):
        return None


def hidden_back(points_world: np.ndarray, sensor_position: np.ndarray, table: Plane, depth_m: float,
                samples: int, margin_share: float, footprint_margin_m: float | None = None,
                turned_top_band_m: float | None = None, top_trim_share: float | None = None,
                top_unseen_margin_m: float | None = None) -> np.ndarray:
    """Points standing for the unseen back of the object behind ``points_world`` (world frame, m).

    Each observed point is pushed away from the sensor along its ray in ``samples`` steps up to
    ``depth_m``; pushed points below the ``table`` plane are dropped (the table is there), and so
    are those farther from the sensor, across the table, than the object's farthest observed point
    by more than ``margin_share`` of the object's observed extent that way, or (with
    ``footprint_margin_m``) farther than that from the observed footprint (:func:`inside_footprint`)
    (symmetry: the back is about where the front and the top say it ends). With
    ``turned_top_band_m`` both bounds take the observed points and the same turned half a turn
    about the top's centre (:func:`turned_about_top`, the centre found with ``top_trim_share``).
    Neither bound holds when the sensor sees no top face (:func:`sensor_below_top` with
    ``top_unseen_margin_m``): the back is then the shadow alone.
    """
    if len(points_world) == 0 or samples == 0 or depth_m == 0:
        return np.zeros((0, 3))
    shadow = occlusion_shadow(points_world, sensor_position, depth_m, samples)
    shadow = shadow[table.signed_distance(shadow) >= 0.0]
    bounds = symmetry_bounds(points_world, sensor_position, table, margin_share, footprint_margin_m,
                             turned_top_band_m, top_trim_share, top_unseen_margin_m)
    return shadow if bounds is None else shadow[bounds.contains(shadow)]


@dataclass(frozen=True)
class SymmetryBounds:
    """Where the symmetry bounds of :func:`hidden_back` say the back ends: no farther than ``far_m``
    along ``away`` (across the table, away from the sensor), and with ``footprint`` (the observed
    footprint's hull on the table's ``axes``; None: degenerate) within ``footprint_margin_m`` of it
    (None: no footprint bound)."""

    away: np.ndarray
    far_m: float
    axes: np.ndarray
    footprint: ConvexHull | None
    footprint_margin_m: float | None

    def contains(self, points_world: np.ndarray) -> np.ndarray:
        """Mask: which of ``points_world`` (world, m) the bounds keep as the object's back."""
        within = points_world @ self.away <= self.far_m
        if self.footprint_margin_m is not None and self.footprint is not None and within.any():
            within[within] = within_hull(points_world[within] @ self.axes, self.footprint, self.footprint_margin_m)
        return within


def symmetry_bounds(points_world: np.ndarray, sensor_position: np.ndarray, table: Plane, margin_share: float,
                    footprint_margin_m: float | None = None, turned_top_band_m: float | None = None,
                    top_trim_share: float | None = None, top_unseen_margin_m: float | None = None
                    ) -> SymmetryBounds | None:
    """The :class:`SymmetryBounds` of the object's observed ``points_world`` seen from
    ``sensor_position``: the farthest observed point (or the same turned half a turn about the
    top's centre, :func:`turned_about_top`, with ``turned_top_band_m``) plus ``margin_share`` of the
    observed extent that way, and with ``footprint_margin_m`` the footprint of both. None when no
    bound holds (:func:`symmetry_bounds_hold`)."""
    if not symmetry_bounds_hold(points_world, sensor_position, table, top_unseen_margin_m):
        return None
    away = horizontal_view_direction(sensor_position, points_world.mean(axis=0), table.normal)
    bound = points_world
    if turned_top_band_m is not None:
        bound = np.concatenate([points_world, turned_about_top(points_world, table.normal, turned_top_band_m,
                                                                  top_trim_share)])
    far = float((bound @ away).max()) + margin_share * float(np.ptp(points_world @ away))
    axes = table_plane_axes(table.normal)
    footprint = None if footprint_margin_m is None else footprint_hull(bound @ axes)
    return SymmetryBounds(away, far, axes, footprint, footprint_margin_m)


def symmetry_bounds_hold(points_world: np.ndarray, sensor_position: np.ndarray, table: Plane,
                         top_unseen_margin_m: float | None) -> bool:
    """Whether the back's symmetry bounds hold for the observed ``points_world``: the sensor does not
    look straight down on them and sees a top face (:func:`sensor_below_top`)."""
    return horizontal_view_direction(sensor_position, points_world.mean(axis=0), table.normal) is not None and \
        not sensor_below_top(points_world, sensor_position, table, top_unseen_margin_m)


def shadow_down_to_table(points_world: np.ndarray, sensor_position: np.ndarray, table: Plane, from_m: float,
                         step_m: float, max_depth_m: float) -> np.ndarray:
    """The occlusion shadow of ``points_world`` beyond ``from_m`` along each ray, every ``step_m``,
    on to where the ray meets the ``table`` (at most ``max_depth_m`` behind its point; a ray that
    does not go down stops at ``from_m``): the unseen space under what the camera saw, where a tall
    prism seen from high above runs down to the table (m, world)."""
    rays = points_world - sensor_position
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    down = -(rays @ table.normal)
    height = table.signed_distance(points_world)
    reach = np.where(down > 1e-6, height / np.maximum(down, 1e-6), from_m)
    reach = np.minimum(reach, max_depth_m)
    steps = np.arange(from_m + step_m, max(from_m, float(reach.max())) + 1e-9, step_m)
    if len(steps) == 0:
        return np.zeros((0, 3))
    depth = np.broadcast_to(steps[:, None], (len(steps), len(points_world)))
    keep = depth <= reach[None] + 1e-9
    return (points_world[None] + depth[..., None] * rays[None])[keep]


def unseen_support(points_world: np.ndarray, sensor_position: np.ndarray, table: Plane, depth_m: float,
                   samples: int, gap_m: float | None, max_depth_m: float) -> np.ndarray:
    """What holds up the object when its hidden back (each observed point's shadow, ``depth_m``
    along its ray) ends more than ``gap_m`` above the table everywhere (m, world): nothing seen or
    modelled then reaches the table, so something unseen does. :func:`shadow_down_to_table` beyond
    ``depth_m``, in the back's steps; none when the back reaches the table (or ``gap_m`` is None)."""
    if gap_m is None or len(points_world) == 0 or samples == 0 or depth_m == 0:
        return np.zeros((0, 3))
    rays = points_world - sensor_position
    down = -(rays @ table.normal) / np.linalg.norm(rays, axis=1)
    if float((table.signed_distance(points_world) - depth_m * np.maximum(down, 0.0)).min()) <= gap_m:
        return np.zeros((0, 3))             # the hidden back reaches the table somewhere
    support = shadow_down_to_table(points_world, sensor_position, table, depth_m, depth_m / samples, max_depth_m)
    return support[table.signed_distance(support) >= 0.0]


def sensor_below_top(points_world: np.ndarray, sensor_position: np.ndarray, table: Plane,
                     margin_m: float | None) -> bool:
    """Whether the sensor is no higher above the ``table`` than the highest observed point plus
    ``margin_m`` (m; None: never): it then sees no top face, so the observed points' extent along the
    view and their footprint are the front's alone, and bound nothing behind it."""
    if margin_m is None:
        return False
    return float(table.signed_distance(sensor_position[None])[0]) <= float(table.signed_distance(points_world).max()) + margin_m


def centre_of_mass_estimate(observed_world: np.ndarray, back_world: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Centre-of-mass estimate (world, m). Across the table (normal ``up``): the area centroid of
    the footprint, the convex hull of the observed points' and the modelled back's vertical
    projection (the camera samples the surface it faces far more densely than the rest, so the
    points' own mean leans toward it: on the paper's objects seen from the survey view, 12 mm
    median error against 3.5 mm for the footprint's centroid); along ``up``: the points' mean.
    The points' mean alone where the footprint is degenerate."""
    both = np.concatenate([observed_world, back_world]) if len(back_world) else observed_world
    mean = both.mean(axis=0)
    axes = table_plane_axes(up)
    centroid = footprint_centroid(both @ axes)
    if centroid is None:
        return mean
    return axes @ centroid + (mean @ up) * up


def footprint_centroid(points_2d: np.ndarray) -> np.ndarray | None:
    """Area centroid (m) of the convex hull of ``points_2d`` (N, 2); None when it has no area."""
    hull = footprint_hull(points_2d)
    if hull is None:
        return None
    corners = hull.points[hull.vertices]                   # counter-clockwise
    following = np.roll(corners, -1, axis=0)
    cross = corners[:, 0] * following[:, 1] - following[:, 0] * corners[:, 1]
    area = cross.sum() / 2
    if abs(area) < AREA_EPS_M2:
        return None
    return ((corners + following) * cross[:, None]).sum(axis=0) / (6 * area)


def across_table(points_world: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(N, 4) coordinates (m) of ``points_world`` across the table (normal ``up``) along the four
    distinct axes of :data:`OCTAGON_DIRECTIONS`: a point set's width is their largest spread."""
    axes = OCTAGON_DIRECTIONS[:4] / np.linalg.norm(OCTAGON_DIRECTIONS[:4], axis=1, keepdims=True)
    return (points_world @ table_plane_axes(up)) @ axes.T


def trimmed_top(height: np.ndarray, outliers: int) -> float:
    """The highest of ``height`` once its ``outliers`` highest are set aside (a stray point or two
    of depth noise above a top)."""
    return float(np.partition(height, len(height) - 1 - outliers)[len(height) - 1 - outliers]) \
        if len(height) > outliers else float(height.max())


def band_widths(points_world: np.ndarray, up: np.ndarray, top_m: float, band_m: float, bands: int
                ) -> tuple[np.ndarray, np.ndarray]:
    """(depths, widths) in m: for each of ``bands`` slabs ``band_m`` deep below the height
    ``top_m`` (along the table normal ``up``) that holds two points or more of ``points_world``,
    its middle's depth below that top and the points' width across the table there (their largest
    spread along the axes of :func:`across_table`)."""
    slab = np.floor((top_m - points_world @ up) / band_m).astype(np.int64)
    inside = (slab >= 0) & (slab < bands)
    if not inside.any():
        return np.zeros(0), np.zeros(0)
    order = np.argsort(slab[inside], kind="stable")
    slab, along = slab[inside][order], across_table(points_world[inside][order], up)
    starts = np.flatnonzero(np.r_[True, slab[1:] != slab[:-1]])
    spread = np.maximum.reduceat(along, starts, axis=0) - np.minimum.reduceat(along, starts, axis=0)
    kept = np.diff(np.r_[starts, len(slab)]) >= 2
    return (slab[starts][kept] + 0.5) * band_m, spread.max(axis=1)[kept]


def line_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(slope, intercept) of the least-squares line y = slope x + intercept (x not all equal)."""
    dx = x - x.mean()
    slope = float(dx @ (y - y.mean()) / (dx @ dx))
    return slope, float(y.mean() - slope * x.mean())


def lost_tip(points_world: np.ndarray, up: np.ndarray, band_m: float, bands: int, top_outliers: int,
             max_width_m: float, narrowing_range: tuple[float, float], edge_loss_m: float, max_height_m: float,
             step_m: float) -> np.ndarray:
    """Points standing for the top of a narrowing object that the sensor lost (world, m): a column
    above the observed top's centre, as tall as the top's narrowing, carried on, takes to run out
    of width (at most ``max_height_m``), one point every ``step_m``.

    A depth sensor drops the pixels at depth edges and at grazing incidence; a tip a few pixels
    wide (a cone's apex, a spike) is all edge and grazing, so it is not seen, and the highest
    observed point lies below the true top (1-8 mm on cones of 60-100 mm seen from 0.3-0.9 m). The
    widths of the top ``bands`` slabs (:func:`band_widths`, ``band_m`` deep) get a least-squares
    line in the depth below the top (the highest point once ``top_outliers`` stray ones above it are
    set aside: :func:`trimmed_top`). The same edges narrow every seen width by ``edge_loss_m``, so
    the true width at the top is the line's there (at most ``max_width_m``) plus that, and over the
    line's narrowing (m of width per m of height, within ``narrowing_range``) it gives the height
    lost. Empty for a top that does not narrow (a box's, a can's: seen whole), narrows fast (a
    dome's, whose top is wide enough to be seen: the line's width at its top is its curve's chord)
    or is wide where it ends (a ball's, a bottle's cap), and for a band of 0."""
    if band_m <= 0 or max_height_m <= 0 or len(points_world) == 0:
        return np.zeros((0, 3))
    height = points_world @ up
    top = trimmed_top(height, top_outliers)
    depths, widths = band_widths(points_world, up, top, band_m, bands)
    if len(depths) < 3:
        return np.zeros((0, 3))
    narrowing, width_at_top = line_fit(depths, widths)
    if not narrowing_range[0] <= narrowing <= narrowing_range[1] or width_at_top > max_width_m \
            or width_at_top + edge_loss_m <= 0:
        return np.zeros((0, 3))
    reach = min((width_at_top + edge_loss_m) / narrowing, max_height_m)
    centre = points_world[(height >= top - band_m) & (height <= top)].mean(axis=0)
    lifts = np.arange(step_m, reach + 1e-12, step_m) if reach >= step_m else np.array([reach])
    return centre + (top - float(centre @ up) + lifts)[:, None] * up
