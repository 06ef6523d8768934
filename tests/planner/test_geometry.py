"""Eq. (4) against scipy, the object frame of eq. (1) and its degenerate case, and equivariance."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from zgrasp.common.geometry import rotate_point_about_line, rotation_about_axis
from zgrasp.services.planner.frames import object_frame
from zgrasp.services.planner.next_view import rotated_sensor
from zgrasp.services.planner.pipeline import plan

from . import scenes as S
from .conftest import TABLE_HEIGHT as TH
from .conftest import render


@pytest.mark.parametrize("seed", range(5))
def test_eq4_matches_scipy_rotvec(seed):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    beta = rng.uniform(-np.pi, np.pi)
    expected = Rotation.from_rotvec(axis * beta).as_matrix()
    np.testing.assert_allclose(rotation_about_axis(axis, beta), expected, atol=1e-12)
    p, o = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(rotate_point_about_line(p, o, axis, beta), expected @ (p - o) + o, atol=1e-12)


def test_next_view_is_eq4_rotation_about_object_y_through_oc(params):
    rng = np.random.default_rng(7)
    pts = rng.normal(size=(500, 3)) * [0.02, 0.02, 0.08] + [0.1, 0.2, 0.9]
    T = S.look_at_optical([0.1, -0.3, 1.2], [0.1, 0.2, 0.9])
    frame = object_frame(pts, T, params)
    beta = 0.6
    T_next = rotated_sensor(frame, T, beta, params.sensor_min_range_m)
    R = Rotation.from_rotvec(frame.rotation[:, 1] * beta).as_matrix()
    np.testing.assert_allclose(T_next[:3, 3], R @ (T[:3, 3] - frame.origin) + frame.origin, atol=1e-9)
    view = frame.origin - T_next[:3, 3]
    np.testing.assert_allclose(T_next[:3, 2], view / np.linalg.norm(view), atol=1e-9)  # looks at Oc


def test_next_view_keeps_at_least_the_sensor_min_range(params):
    pts = np.random.default_rng(1).normal(size=(300, 3)) * [0.02, 0.02, 0.08] + [0, 0, 0.8]
    T = S.look_at_optical([0, -0.1, 0.85], [0, 0, 0.8])      # only ~0.11 m away
    frame = object_frame(pts, T, params)
    T_next = rotated_sensor(frame, T, 0.3, params.sensor_min_range_m)
    assert np.linalg.norm(T_next[:3, 3] - frame.origin) == pytest.approx(params.sensor_min_range_m)


def assert_rotation(R):
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_object_frame_follows_eq1(params):
    rng = np.random.default_rng(0)
    axis = np.array([0.3, 0.1, 1.0]) / np.linalg.norm([0.3, 0.1, 1.0])
    pts = rng.normal(size=(2000, 1)) * 0.08 * axis + rng.normal(size=(2000, 3)) * 0.01 + [0.2, 0.1, 0.9]
    T = S.look_at_optical([0.2, -0.4, 1.1], [0.2, 0.1, 0.9])
    frame = object_frame(pts, T, params)
    X, Y, Z = frame.rotation.T
    assert_rotation(frame.rotation)
    assert not frame.degenerate
    np.testing.assert_allclose(frame.origin, pts.mean(axis=0))
    assert abs(Y @ axis) > 0.99 and Y[2] > 0                    # principal axis, pointing up
    s = T[:3, 3] - frame.origin
    expected_x = np.cross(s, Y)                                 # X = OcPs x OcPp
    np.testing.assert_allclose(X, expected_x / np.linalg.norm(expected_x), atol=1e-9)
    assert Z @ s < 0                                            # Z points from the sensor into the object


def test_object_frame_when_sensor_lies_on_the_principal_axis(params):
    rng = np.random.default_rng(2)
    sensor = np.array([0.0, -0.5, 0.9])
    centre = np.array([0.0, 0.0, 0.8])
    along = (centre - sensor) / np.linalg.norm(centre - sensor)
    pts = centre + rng.normal(size=(1000, 1)) * 0.1 * along + rng.normal(size=(1000, 3)) * [0.03, 0.005, 0.005]
    frame = object_frame(pts, S.look_at_optical(sensor, centre), params)
    assert frame.degenerate
    assert_rotation(frame.rotation)
    Y = frame.rotation[:, 1]
    ray = (frame.origin - sensor) / np.linalg.norm(frame.origin - sensor)
    assert abs(Y @ ray) < 1e-9                                  # Y across the view ray ...
    assert abs(Y[0]) > 0.95                                     # ... along the cloud's widest spread there


def test_degenerate_view_in_a_scene_still_plans(params):
    bar = S.on_table(S.box((0.03, 0.30, 0.03)), TH)            # long bar pointing at the camera
    scene = S.Scene([bar], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.015), 0.5, 8, 0))
    result = plan(points, T, params)
    assert result.kind == "grasp", result.reason                 # a 30 mm bar fits the hand from this view
    assert result.trace.frame is not None and result.trace.frame.degenerate
    assert_rotation(result.trace.frame.rotation)
    assert_rotation(result.grasp.T_world_tcp[:3, :3])
    assert abs(result.grasp.width_m - 0.03) < 0.004               # across the bar, not along its 300 mm
    assert abs(result.grasp.T_world_tcp[:3, 1] @ [1.0, 0.0, 0.0]) > 0.9


def test_squat_cloud_uses_table_normal(params):
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(1000, 3)) * [0.03, 0.035, 0.025] + [0, 0, 0.8]
    up = np.array([0.0, 0.05, 1.0]) / np.linalg.norm([0.0, 0.05, 1.0])
    frame = object_frame(pts, S.look_at_optical([0, -0.4, 1.0], [0, 0, 0.8]), params, up=up)
    np.testing.assert_allclose(frame.rotation[:, 1], up, atol=1e-9)


# ----------------------------------------------------------------------------- equivariance

def yaw_motion(yaw: float, t) -> np.ndarray:
    return S.pose(S.rot_z(yaw), t)


@pytest.mark.parametrize("motion", [yaw_motion(0.7, (0.3, -0.2, 0.15)), yaw_motion(-2.1, (-1.0, 0.5, -0.3))])
def test_grasp_moves_with_the_scene(params, motion):
    scene = S.Scene([S.on_table(S.sport_water_bottle(), TH, yaw_rad=0.4)], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.12), 0.5, 35, 20))
    a, b = plan(points, T, params), plan(points, motion @ T, params)
    assert a.kind == b.kind == "grasp"
    np.testing.assert_allclose(b.grasp.T_world_tcp, motion @ a.grasp.T_world_tcp, atol=1e-6)
    assert b.grasp.width_m == pytest.approx(a.grasp.width_m, abs=1e-9)


def test_next_view_moves_with_the_scene(params):
    scene = S.Scene([S.on_table(S.box((0.14, 0.05, 0.25)), TH, yaw_rad=0.5)], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.12), 0.6, 20, 0))
    motion = yaw_motion(1.3, (0.4, 0.1, -0.2))
    a, b = plan(points, T, params), plan(points, motion @ T, params)
    assert a.kind == b.kind == "next_view"
    np.testing.assert_allclose(b.next_view.T_world_sensor, motion @ a.next_view.T_world_sensor, atol=1e-6)
    assert b.next_view.beta_rad == pytest.approx(a.next_view.beta_rad, abs=1e-9)


def test_plans_repeat_exactly(params):
    scene = S.Scene([S.on_table(S.beer_bottle(), TH)], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.1), 0.5, 30, 0))
    a, b = plan(points, T, params), plan(points.copy(), T.copy(), params)
    np.testing.assert_array_equal(a.grasp.T_world_tcp, b.grasp.T_world_tcp)


def test_organized_and_flat_clouds_give_the_same_plan(params):
    scene = S.Scene([S.on_table(S.beer_bottle(), TH)], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.1), 0.5, 30, 0))
    a, b = plan(points, T, params), plan(points.reshape(-1, 3), T, params)
    np.testing.assert_allclose(a.grasp.T_world_tcp, b.grasp.T_world_tcp, atol=1e-12)
