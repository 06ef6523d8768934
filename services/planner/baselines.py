"""Baseline grasp planners for the benchmark, served beside the paper's algorithm (``planner=...``).

Both take the same input and give the same :class:`~zgrasp.services.planner.pipeline.PlanResult` as
:func:`zgrasp.services.planner.pipeline.plan`, so the service, the executive and the Rerun log treat them
alike. Both reuse the planner's own steps A-C (acquisition, world transform, object frame), its
obstacle set (observed points plus the occlusion shadow) and its hand collision check; they differ
only in how the grasp is chosen. Each uses one view: when it finds nothing it answers ``no_grasp``
(no next view), so "views used" is always 1 for them.

- ``centroid`` (naive): a top-down grasp at the object cloud's centroid with the hand fully
  open, the fingers closing across the principal axis of the cloud's horizontal footprint (the
  cloud must fit between the open fingers on both sides of the centroid), the pads centred at the
  centroid's height unless the palm would then hit the top of the cloud (then as deep as the palm
  allows), and never lower than the table allows. Higher poses are tried when the hand collides.
- ``min_width``: the classic parallel-jaw heuristic of closing along the object's narrowest
  extent: the minimum-width direction of the convex hull of the XOY projection (rotating
  calipers), centred on the hull's extent in that direction and on the projection's centroid
  across it, approaching along the object frame's Z like the main planner, at the depth of the
  object points under the two support lines, deepest collision-free depth first.

Neither computes the paper's force-balance numbers; their plans report ``xoy_angle = xoz_diff = 0``
and say so in the reason.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from zgrasp.common.geometry import make_transform
from zgrasp.services.planner.collision import hand_collisions
from zgrasp.services.planner.grasp_pose import GraspGeometry, depth_candidates, tcp_pose
from zgrasp.services.planner.params import PlannerParams
from zgrasp.services.planner.pipeline import Grasp, PlanResult, _Planner

NO_BALANCE = "baseline: no force-balance numbers"
HEIGHT_SAMPLES = 8

PlanFn = Callable[[np.ndarray, np.ndarray, PlannerParams, int], PlanResult]


def segment(points: np.ndarray, T_world_sensor: np.ndarray, params: PlannerParams,
            view_index: int = 0) -> tuple[_Planner, PlanResult | None]:
    """Steps A-C of the paper with the planner's own functions; the second item is the no-grasp
    result when step A found no table or no object (else None)."""
    planner = _Planner(points, T_world_sensor, params, view_index)
    return planner, planner.segment()


# --- centroid: top-down at the centroid, across the footprint's principal axis -----------------------
def horizontal_principal_axis(points: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Unit principal axis of ``points`` projected on the plane perpendicular to ``up``."""
    centred = points - points.mean(axis=0)
    flat = centred - np.outer(centred @ up, up)
    axis = np.linalg.eigh(flat.T @ flat)[1][:, -1]
    axis -= (axis @ up) * up
    return axis / np.linalg.norm(axis)


def plan_centroid(points: np.ndarray, T_world_sensor: np.ndarray, params: PlannerParams | None = None,
                  view_index: int = 0) -> PlanResult:
    """The naive baseline (module docstring)."""
    params = params or PlannerParams()
    planner, failed = segment(points, T_world_sensor, params, view_index)
    if failed is not None:
        return failed
    t, spec = planner.trace, params.gripper
    with planner.clock("grasp_pose"):
        up = t.table_world.normal
        centroid = t.object_world.mean(axis=0)
        closing = np.cross(up, horizontal_principal_axis(t.object_world, up))   # across the principal axis
        approach = -up
        across = (t.object_world - centroid) @ closing
        width = float(np.ptp(across))
        reach = 2.0 * float(np.max(np.abs(across)))     # the fingers close symmetrically about the centroid
        if reach > params.max_graspable_width_m:
            return planner.result("no_grasp", f"centroid: the cloud reaches {0.5 * reach * 1000:.1f} mm from its "
                                              f"centroid across its principal axis, the open hand "
                                              f"{0.5 * params.max_graspable_width_m * 1000:.1f} mm", failed="E")
        opening = params.max_opening_m                  # naive: open fully, descend, close
        heights = t.table_world.signed_distance(t.object_world)
        half = 0.5 * spec.pad_length_m
        lowest = half + params.table_gap_m                                    # pad tips above the table
        palm_limit = float(heights.max()) + params.table_gap_m - half - spec.palm_gap_m
        start = max(float(t.table_world.signed_distance(centroid[None])[0]), palm_limit, lowest)
        tried = np.linspace(start, max(start, float(heights.max())), HEIGHT_SAMPLES)
        R = np.column_stack([np.cross(closing, approach), closing, approach])
        foot = centroid - float(t.table_world.signed_distance(centroid[None])[0]) * up
        T_low = make_transform(R, foot + start * up)
        reports = hand_collisions(T_low, tried - start, planner.obstacles(), t.table_world, spec, opening,
                                  params.approach_distance_m, params.point_clearance_m, params.table_gap_m)
        for h, report in zip(tried, reports):
            if report.free:
                T = make_transform(R, foot + h * up)
                geometry = GraspGeometry(np.zeros(2), np.array([1.0, 0.0]), width, width, opening)
                grasp = Grasp(T, width, opening, 0.0, 0.0, 0, geometry, report, float(h))
                return planner.result("grasp", f"centroid: top-down at the centroid, {h * 1000:.0f} mm above the "
                                               f"table, width {width * 1000:.1f} mm ({NO_BALANCE})", grasp=grasp)
    return planner.result("no_grasp", f"collision: no collision-free top-down grasp at the centroid over "
                                      f"{HEIGHT_SAMPLES} heights (lowest: {reports[0].reason})", failed="collision")


# --- min_width: close along the minimum width of the XOY convex hull ---------------------------------
def min_width_direction(xy: np.ndarray) -> tuple[float, np.ndarray]:
    """Rotating calipers: the least width of the convex hull of ``xy`` (m) and the unit direction
    across it (the normal of the hull edge that attains it)."""
    hull = xy[ConvexHull(xy).vertices]
    edges = np.roll(hull, -1, axis=0) - hull
    lengths = np.linalg.norm(edges, axis=1)
    keep = lengths > 1e-9
    normals = np.column_stack([-edges[keep, 1], edges[keep, 0]]) / lengths[keep, None]
    spans = hull @ normals.T                                       # (V, E) projections on every normal
    widths = spans.max(axis=0) - spans.min(axis=0)
    k = int(np.argmin(widths))
    return float(widths[k]), normals[k]


def plan_min_width(points: np.ndarray, T_world_sensor: np.ndarray, params: PlannerParams | None = None,
                   view_index: int = 0) -> PlanResult:
    """The minimum-width baseline (module docstring)."""
    params = params or PlannerParams()
    planner, failed = segment(points, T_world_sensor, params, view_index)
    if failed is not None:
        return failed
    t = planner.trace
    with planner.clock("contour"):
        t.contour_points = xy = planner.raw_object_xoy()
        try:
            width, closing = min_width_direction(xy)
        except (QhullError, ValueError) as e:
            return planner.result("no_grasp", f"min_width: no convex hull of {len(xy)} XOY points ({e})", failed="D")
    if width > params.max_graspable_width_m:
        return planner.result("no_grasp", f"min_width: least hull width {width * 1000:.1f} mm > "
                                          f"{params.max_graspable_width_m * 1000:.1f} mm", failed="E")
    with planner.clock("grasp_pose"):
        along = np.array([-closing[1], closing[0]])
        proj = xy @ closing
        lo, hi = float(proj.min()), float(proj.max())
        s = float(np.mean(xy @ along))
        centre = 0.5 * (lo + hi) * closing + s * along
        opening = min(width + 2.0 * params.finger_clearance_m, params.max_opening_m)
        geometry = GraspGeometry(centre, closing, width, width, opening)
        # contact depth: the object points under the two support lines, within the pads' width
        pts = t.object_points
        p_n, p_a = pts[:, :2] @ closing, pts[:, :2] @ along
        band = params.xoz_boundary_band_m
        near = (np.abs(p_a - s) <= 0.5 * float(params.hand_width_m)) & ((p_n <= lo + band) | (p_n >= hi - band))
        contact_z = float(np.median(pts[near, 2])) if near.any() else 0.0
        depths = depth_candidates(contact_z, params)
        T_deepest = tcp_pose(t.frame, geometry, float(depths[0]))
        reports = hand_collisions(T_deepest, depths[0] - depths, planner.obstacles(), t.table_world, params.gripper,
                                  opening, params.approach_distance_m, params.point_clearance_m, params.table_gap_m)
        for depth, report in zip(depths, reports):
            if report.free:
                grasp = Grasp(tcp_pose(t.frame, geometry, float(depth)), width, opening, 0.0, 0.0, 0, geometry,
                              report, float(depth))
                return planner.result("grasp", f"min_width: closing across the least hull width {width * 1000:.1f} mm "
                                               f"({NO_BALANCE})", grasp=grasp)
    return planner.result("no_grasp", f"collision: no collision-free depth for the min-width grasp "
                                      f"({reports[-1].reason})", failed="collision")


BASELINES: dict[str, PlanFn] = {"centroid": plan_centroid, "min_width": plan_min_width}
