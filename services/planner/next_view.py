"""Step H of the paper: where to look from when this view gives no grasp (Figs. 10, 11, eq. (4)).

The main plane of the object cloud is projected onto XOZ, where it is a line; alpha is its angle
to the Z axis and d its length. If d exceeds the grasping range the sensor moves to the plane's
tangent direction (beta = alpha), otherwise to its perpendicular (beta = pi/2 - alpha). The move
is a rotation of the sensor position about the object's Y axis through Oc by beta (eq. (4)),
toward the chosen direction; the distance R to Oc is kept, and never below the sensor's minimum
range, and the new sensor looks at Oc.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zgrasp.common.geometry import look_at, rotate_point_about_line, rotation_about_axis
from zgrasp.services.planner.acquire import ransac_settings
from zgrasp.services.planner.frames import ObjectFrame
from zgrasp.services.planner.params import PlannerParams
from zgrasp.services.planner.plane import Plane, ransac_plane


@dataclass(frozen=True)
class MainPlaneLine:
    """The main plane (object frame), its inliers, and its XOZ projection: direction, length d, alpha."""

    plane: Plane
    inliers: np.ndarray        # (N,) mask over the object points
    direction_xz: np.ndarray   # unit (x, z) along the projected line
    normal_xz: np.ndarray      # unit (x, z) across it
    ends_xz: np.ndarray        # (2, 2) end points of the projected inliers along the line (m)
    length_m: float            # the paper's d
    alpha_rad: float           # angle between the projected line and the Z axis, in [0, pi/2]


@dataclass(frozen=True)
class NextView:
    """A viewpoint for the next cloud: sensor pose, the paper's beta, the signed rotation about Y."""

    T_world_sensor: np.ndarray
    beta_rad: float            # magnitude of the rotation applied about the object's Y axis
    rotation_rad: float        # signed rotation about +Y (right hand)
    rule: str                  # "tangent" (d > range: beta = alpha) or "perpendicular" (beta = pi/2 - alpha)
    line: MainPlaneLine | None  # the main plane (step H views); None for an orbit view
    distance_m: float          # R, from the new sensor position to Oc
    reason: str


def main_plane(points_object: np.ndarray, params: PlannerParams) -> Plane | None:
    """RANSAC main plane of the object (seeded), with its normal near the XOZ plane so it projects to a line."""
    plane = ransac_plane(
        points_object, ransac_settings(params, params.main_plane_threshold_m),
        normal_prior=np.array([0.0, 1.0, 0.0]), min_prior_cos=0.0,
        max_prior_cos=float(np.sin(params.main_plane_max_tilt_rad)),
    )
    if plane is None or plane.inliers < params.main_plane_min_points:
        return None
    return plane


def project_main_plane(points_object: np.ndarray, plane: Plane, threshold_m: float) -> MainPlaneLine:
    """Fig. 11: the main plane on XOZ, a line across its normal's (x, z); its length d and alpha."""
    normal_xz = plane.normal[[0, 2]] / np.linalg.norm(plane.normal[[0, 2]])
    direction_xz = np.array([-normal_xz[1], normal_xz[0]])
    inliers = np.abs(plane.signed_distance(points_object)) < threshold_m
    xz = points_object[inliers][:, [0, 2]]
    along = xz @ direction_xz
    foot = float(np.mean(xz @ normal_xz)) * normal_xz
    ends = np.array([foot + along.min() * direction_xz, foot + along.max() * direction_xz])
    alpha = float(np.arccos(np.clip(abs(direction_xz[1]), 0.0, 1.0)))
    return MainPlaneLine(plane, inliers, direction_xz, normal_xz, ends, float(np.ptp(along)), alpha)


def rotation_toward(target_xz: np.ndarray) -> float:
    """Signed angle about +Y taking the sensor side (-Z in the object frame) onto ``target_xz``.

    A right-handed rotation by theta about Y maps -Z to (-sin theta, -cos theta) in (x, z).
    """
    return float(np.arctan2(-target_xz[0], -target_xz[1]))


def beta_rule(line: MainPlaneLine, grasp_range_m: float) -> tuple[str, float, np.ndarray]:
    """The paper's rule: tangent (beta = alpha) when d > range, else perpendicular (beta = pi/2 - alpha).

    Returns the rule, beta and the target direction on the sensor's side of the object (z < 0).
    """
    if line.length_m > grasp_range_m:
        rule, beta, target = "tangent", line.alpha_rad, line.direction_xz
    else:
        rule, beta, target = "perpendicular", 0.5 * np.pi - line.alpha_rad, line.normal_xz
    return rule, float(beta), (target if target[1] <= 0 else -target)


def rotated_sensor(frame: ObjectFrame, T_world_sensor: np.ndarray, angle_rad: float, min_range_m: float,
                   distance_m: float | None = None) -> np.ndarray:
    """Eq. (4): the sensor rotated by ``angle_rad`` about the object's Y axis through Oc, at R >= the
    minimum range (R = ``distance_m`` if given, else the current distance), looking at Oc with the
    image's up rotated along."""
    T = np.asarray(T_world_sensor, float)
    axis = frame.rotation[:, 1]
    position = rotate_point_about_line(T[:3, 3], frame.origin, axis, angle_rad)
    offset = position - frame.origin
    distance = max(float(np.linalg.norm(offset)) if distance_m is None else distance_m, min_range_m)
    position = frame.origin + offset / np.linalg.norm(offset) * distance
    up = rotation_about_axis(axis, angle_rad) @ -T[:3, 1]
    return look_at(position, frame.origin, up)


def next_views_above_table(points_object: np.ndarray, frame: ObjectFrame, T_world_sensor: np.ndarray,
                           table_world: Plane, params: PlannerParams, why: str) -> list[NextView] | str:
    """Step H: every candidate viewpoint above the table in the paper's order (the rotation toward
    the main plane's direction, the other way round, then both nearer at
    ``next_view_near_distance_m``), or a one-line reason why there is none."""
    plane = main_plane(points_object, params)
    if plane is None:
        return f"H: no main plane in the object cloud (after {why})"
    line = project_main_plane(points_object, plane, params.main_plane_threshold_m)
    rule, beta, target = beta_rule(line, float(params.grasp_range_m))
    current = float(np.linalg.norm(np.asarray(T_world_sensor)[:3, 3] - frame.origin))
    distances = [None] + ([params.next_view_near_distance_m] if params.next_view_near_distance_m < current else [])
    views = []
    for distance, direction in ((d, t) for d in distances for t in (target, -target)):
        angle = rotation_toward(direction)
        T_next = rotated_sensor(frame, T_world_sensor, angle, params.sensor_min_range_m, distance)
        if float(table_world.signed_distance(T_next[None, :3, 3])[0]) >= params.next_view_min_height_m:
            reason = (f"{why}; main plane d = {line.length_m * 1000:.1f} mm "
                      f"{'>' if rule == 'tangent' else '<='} range -> {rule} view, "
                      f"alpha = {np.degrees(line.alpha_rad):.1f} deg, rotate {np.degrees(angle):+.1f} deg about Y")
            views.append(NextView(T_next, abs(angle), angle, rule, line,
                                  float(np.linalg.norm(T_next[:3, 3] - frame.origin)), reason))
    return views


def plan_next_view(points_object: np.ndarray, frame: ObjectFrame, T_world_sensor: np.ndarray, table_world: Plane,
                   params: PlannerParams, why: str, alternative: int = 0) -> NextView | str:
    """Step H: the next viewpoint, or a one-line reason why there is none.

    The rotation toward the main plane's direction can go either way round, at the current distance
    or nearer (``next_view_near_distance_m``); ``alternative`` = k skips the first k of these views
    that are above the table (the arm could not reach them)."""
    views = next_views_above_table(points_object, frame, T_world_sensor, table_world, params, why)
    if isinstance(views, str):
        return views
    if alternative < len(views):
        return views[alternative]
    if views:
        return f"H: no further next view above the table (alternative {alternative} asked, after {why})"
    return f"H: both next views would be below the table (after {why})"
