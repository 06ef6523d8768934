"""Ranked candidate next views (``multi_approach``): the paper's step H views first, then an orbit.

The executive tries them in order until the arm reaches one. When the object ran out of the view
(:mod:`zgrasp.services.planner.field_of_view`: beyond the image's border or nearer than the
sensor's minimum range), first the same side again, farther back and centred on Oc
(:func:`recentred_view`). Then the views of the paper's step H
(:func:`zgrasp.services.planner.next_view.plan_next_view`: the rotation toward the main plane's
direction, the other way round, then nearer), then sensor poses on an orbit about the table
normal through Oc: each rotation of ``view_rotations_rad`` from the current azimuth, at each
elevation of ``view_elevations_rad`` above the table, at the current distance and at
``next_view_near_distance_m``, looking at Oc. Orbit views are ranked by how much of the unseen
side they face (a rotation near 90 degrees first), then nearer to the current distance first.
Every view stays ``next_view_min_height_m`` above the table and at least the sensor's minimum
range from Oc. Pure numpy.
"""

from __future__ import annotations

import numpy as np

from zgrasp.common.geometry import look_at, rotation_about_axis
from zgrasp.services.planner.frames import ObjectFrame
from zgrasp.services.planner.next_view import NextView, next_views_above_table
from zgrasp.services.planner.params import PlannerParams
from zgrasp.services.planner.plane import Plane


def paper_views(points_object: np.ndarray, frame: ObjectFrame, T_world_sensor: np.ndarray, table: Plane,
                params: PlannerParams, why: str) -> list[NextView]:
    """Every view of the paper's step H above the table, in its own order (none without a main plane)."""
    views = next_views_above_table(points_object, frame, T_world_sensor, table, params, why)
    return [] if isinstance(views, str) else views


def orbit_view(origin: np.ndarray, up: np.ndarray, azimuth_dir: np.ndarray, rotation_rad: float,
               elevation_rad: float, distance_m: float) -> np.ndarray:
    """T_world_sensor on the orbit about ``up`` through ``origin``: the horizontal ``azimuth_dir``
    rotated by ``rotation_rad``, raised by ``elevation_rad``, at ``distance_m``, looking at the origin."""
    horizontal = rotation_about_axis(up, rotation_rad) @ azimuth_dir
    eye = origin + distance_m * (np.cos(elevation_rad) * horizontal + np.sin(elevation_rad) * up)
    return look_at(eye, origin, up)


def orbit_views(frame: ObjectFrame, T_world_sensor: np.ndarray, table: Plane, params: PlannerParams,
                why: str) -> list[NextView]:
    """The orbit candidates (module docstring), ranked."""
    up, origin = table.normal, frame.origin
    to_sensor = np.asarray(T_world_sensor)[:3, 3] - origin
    current = float(np.linalg.norm(to_sensor))
    horizontal = to_sensor - (to_sensor @ up) * up
    if np.linalg.norm(horizontal) < 1e-6:              # the sensor straight above: any azimuth
        horizontal = np.cross(up, frame.rotation[:, 0])
    horizontal /= np.linalg.norm(horizontal)
    distances = sorted({max(current, params.sensor_min_range_m),
                        max(min(current, params.next_view_near_distance_m), params.sensor_min_range_m)},
                       key=lambda d: abs(d - current))
    ranked = []
    for rotation in params.view_rotations_rad:
        for elevation in params.view_elevations_rad:
            for rank_d, distance in enumerate(distances):
                T = orbit_view(origin, up, horizontal, rotation, elevation, distance)
                if float(table.signed_distance(T[None, :3, 3])[0]) < params.next_view_min_height_m:
                    continue
                key = (abs(abs(rotation) - 0.5 * np.pi), rank_d, abs(elevation - 0.5))
                reason = (f"{why}; orbit view: rotate {np.degrees(rotation):+.0f} deg about the table normal, "
                          f"elevation {np.degrees(elevation):.0f} deg, {distance:.2f} m from Oc")
                ranked.append((key, NextView(T, abs(rotation), rotation, "orbit", None, distance, reason)))
    return [view for _, view in sorted(ranked, key=lambda kv: kv[0])]


def recentred_view(frame: ObjectFrame, T_world_sensor: np.ndarray, table: Plane, back_off_m: float,
                   why: str) -> NextView:
    """The sensor moved back ``back_off_m`` (m) along its line to Oc and turned to look at Oc: the
    view for an object that ran out of the view (the image's border or the sensor's minimum range),
    the whole of it in the next image."""
    origin = frame.origin
    away = np.asarray(T_world_sensor)[:3, 3] - origin
    distance = float(np.linalg.norm(away)) + back_off_m
    T = look_at(origin + distance * away / np.linalg.norm(away), origin, table.normal)
    reason = f"{why}; the object runs out of the view: the same side again, centred, {distance:.2f} m from Oc"
    return NextView(T, 0.0, 0.0, "recentred", None, distance, reason)


def axis_to_table_m(table_sensor: Plane) -> float | None:
    """How far (m) the sensor's optical axis runs to the table (``table_sensor``, sensor frame);
    None when it does not meet it ahead."""
    along = float(table_sensor.normal[2])
    depth = -table_sensor.offset / along if along != 0 else -1.0
    return depth if depth > 0 else None


def backed_off_view(T_world_sensor: np.ndarray, table_sensor: Plane, back_off_m: float, why: str) -> NextView:
    """The sensor moved ``back_off_m`` (m) back along its optical axis, turned no way: the view for a
    scene whose object is wholly nearer than the sensor's minimum range (no object to look at).
    Its distance is to where the optical axis meets the table (``table_sensor``, sensor frame)."""
    T = np.array(T_world_sensor, float)
    T[:3, 3] -= back_off_m * T[:3, 2]
    distance = (axis_to_table_m(table_sensor) or 0.0) + back_off_m
    reason = f"{why}; the same view {back_off_m:.2f} m farther back along the optical axis"
    return NextView(T, 0.0, 0.0, "backed_off", None, distance, reason)


def closer_view(T_world_sensor: np.ndarray, table_sensor: Plane, distance_m: float, why: str) -> NextView | None:
    """The sensor moved in along its optical axis, turned no way, until the axis meets the table
    (``table_sensor``, sensor frame) ``distance_m`` (m) away: the view for a scene where nothing
    stood out of the table's noise band, which narrows with the square of the range. None when the
    axis meets the table no farther than that already."""
    depth = axis_to_table_m(table_sensor)
    if depth is None or depth <= distance_m:
        return None
    T = np.array(T_world_sensor, float)
    T[:3, 3] += (depth - distance_m) * T[:3, 2]
    reason = f"{why}; the same view {depth - distance_m:.2f} m closer along the optical axis, {distance_m:.2f} m from the table"
    return NextView(T, 0.0, 0.0, "closer", None, distance_m, reason)


def ranked_next_views(points_object: np.ndarray, frame: ObjectFrame, T_world_sensor: np.ndarray, table: Plane,
                      params: PlannerParams, why: str, back_off_m: float = 0.0) -> list[NextView]:
    """Candidate next sensor poses, best first, at most ``view_max_candidates``; first the
    :func:`recentred_view` ``back_off_m`` farther back when that is above 0 (the object ran out of the view)."""
    views = [recentred_view(frame, T_world_sensor, table, back_off_m, why)] if back_off_m > 0 else []
    views += paper_views(points_object, frame, T_world_sensor, table, params, why)
    views += orbit_views(frame, T_world_sensor, table, params, why)
    return views[:params.view_max_candidates]
