"""The issue's scenes, ray-cast with sensor noise: each checks the plan against the known truth."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.services.planner.pipeline import plan

from . import scenes as S
from .conftest import TABLE_HEIGHT as TH
from .conftest import assert_grasp_collision_free, render, tcp_axes


def horizontal(v: np.ndarray) -> np.ndarray:
    h = np.array([v[0], v[1], 0.0])
    return h / np.linalg.norm(h)


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


# ----------------------------------------------------------------------------- box seen face-on

BOX = (0.06, 0.05, 0.15)


@pytest.fixture(scope="module")
def box_face_on():
    scene = S.Scene([S.on_table(S.box(BOX), TH)], TH)
    cam = S.orbit_pose((0, 0, TH + BOX[2] / 2), 0.5, 0.0, 0.0)  # optical axis along the face normal
    points, T = render(scene, cam)
    return scene, points, T


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_box_face_on_is_parallel_and_measures_its_width(params, seed):
    scene = S.Scene([S.on_table(S.box(BOX), TH)], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + BOX[2] / 2), 0.5, 0.0, 0.0), seed=seed)
    result = plan(points, T, params)
    assert result.kind == "grasp", result.reason
    g = result.grasp
    assert g.xoy_angle_rad < 1e-3
    assert abs(g.width_m - BOX[0]) < 0.002
    assert g.xoz_diff_m < params.xoz_diff_max_m
    origin, _, closing, approach = tcp_axes(result)
    assert abs(closing @ [1, 0, 0]) > 0.999          # closes across the 60 mm face
    assert approach @ [0, 1, 0] > 0.95                # from the camera's side (camera at -y)
    assert abs(origin[0]) < 0.003 and TH < origin[2] < TH + BOX[2]
    assert BOX[0] + 2 * params.min_finger_clearance_m <= g.opening_m <= params.grasp_range_m


def test_box_face_on_grasp_is_collision_free(params, spec, box_face_on):
    scene, points, T = box_face_on
    assert_grasp_collision_free(plan(points, T, params), scene, spec, points)


# ----------------------------------------------------------------------------- upright cylinder

@pytest.mark.parametrize("elevation, azimuth", [(20, 0), (40, 35), (60, -50)])
def test_upright_cylinder_grasped_across_its_diameter(params, spec, elevation, azimuth):
    radius, height = 0.035, 0.15
    scene = S.Scene([S.on_table(S.cylinder(radius, height), TH)], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + height / 2), 0.5, elevation, azimuth), seed=elevation)
    result = plan(points, T, params)
    assert result.kind == "grasp", result.reason
    g = result.grasp
    assert g.xoy_angle_rad < 0.02
    assert abs(g.width_m - 2 * radius) < 0.005
    origin, pad_axis, closing, approach = tcp_axes(result)
    assert abs(closing[2]) < 0.02                      # closing horizontal: across the axis
    # somewhere along the pads' length the closing line passes the axis: they squeeze the diameter
    depth = np.linspace(-spec.pad_length_m / 2, spec.pad_length_m / 2, 81)
    line_points = origin + depth[:, None] * approach          # closing lines through the pads' middle
    across = np.cross(closing, [0.0, 0.0, 1.0])                # horizontal, across the closing line
    miss = np.abs(line_points @ (across / np.linalg.norm(across)))   # horizontal distance to the axis
    chord = 2 * np.sqrt(np.maximum(radius ** 2 - miss.min() ** 2, 0.0))
    assert chord > 2 * radius - 0.001
    assert_grasp_collision_free(result, scene, spec, points)


# ----------------------------------------------------------------------------- cup with a handle

def test_cup_with_handle_behind_is_grasped_on_its_body(params, spec):
    cup = S.on_table(S.ikea_cup(), TH, yaw_rad=np.radians(90))   # handle on the far side (+y)
    scene = S.Scene([cup], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.05), 0.5, 35, 0))
    result = plan(points, T, params)
    assert result.kind == "grasp", result.reason
    assert abs(result.grasp.width_m - 0.074) < 0.005
    origin = result.grasp.T_world_tcp[:3, 3]
    assert np.hypot(origin[0], origin[1]) < 0.037      # between the pads is the body, not the handle
    assert_grasp_collision_free(result, scene, spec, points)


@pytest.mark.parametrize("yaw_deg", [0, 30, 180])
def test_cup_with_handle_beside_never_grasps_the_handle(params, spec, yaw_deg):
    """The default planner grasps the mug's body within two views (the first ranked next view when
    it asks for one), never its handle: the TCP is over the body (the handle ring is 37-80 mm from
    the axis, on the +x side turned by the yaw), and the hand is clear of the true mesh. At 30
    degrees the second view's grasp comes down over the body's top with the hand turned 30 degrees
    from the principal axis (``approach_down_turns_rad``); before those turns it had none."""
    from . import shapes as P

    cup = S.on_table(S.ikea_cup(), TH, yaw_rad=np.radians(yaw_deg))
    scene = S.Scene([cup], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.05), 0.5, 35, 0))
    result = P.plan(points, T, params)
    if result.kind == "next_view":
        points, T = render(scene, result.ranked_views[0].T_world_sensor, seed=1)
        result = P.plan(points, T, params, view_index=1)
    assert result.kind == "grasp", result.reason
    origin = result.grasp.T_world_tcp[:3, 3]
    assert np.hypot(origin[0], origin[1]) < 0.03, origin        # over the body, not the handle
    handle_side = np.array([np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))])
    assert origin[:2] @ handle_side < 0.037                      # not out on the handle's side
    assert result.grasp.opening_m <= params.grasp_range_m
    assert_grasp_collision_free(result, scene, spec, points)


# ----------------------------------------------------------------------------- bottles at random poses

@pytest.mark.parametrize("seed", [3, 4, 5])
@pytest.mark.parametrize("make", [S.spray_bottle, S.sport_water_bottle], ids=["spray", "water"])
def test_upright_bottle_at_random_pose(params, spec, make, seed):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-0.1, 0.1, 2)
    bottle = S.on_table(make(), TH, xy=xy, yaw_rad=rng.uniform(0, 2 * np.pi))
    scene = S.Scene([bottle], TH)
    cam = S.orbit_pose((xy[0], xy[1], TH + 0.12), rng.uniform(0.45, 0.6), rng.uniform(15, 55), rng.uniform(-60, 60))
    points, T = render(scene, cam, seed=seed)
    result = plan(points, T, params)
    assert result.kind == "grasp", result.reason
    g = result.grasp
    origin, _, closing, _ = tcp_axes(result)
    assert abs(closing[2]) < 0.1                        # across the upright bottle
    assert np.hypot(*(origin[:2] - xy)) < 0.03          # on the bottle
    assert g.width_m < 0.075 and g.xoy_angle_rad < 0.05
    assert_grasp_collision_free(result, scene, spec, points)


@pytest.mark.parametrize("elevation", [50, 80])
def test_lying_bottle_at_random_yaw(params, spec, elevation):
    yaw = 0.7
    on_side = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])  # bottle axis along world x, then yawed
    bottle = S.on_table(S.bottle(), TH, yaw_rad=yaw, R=on_side)
    scene = S.Scene([bottle], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.035), 0.5, elevation, 15))
    result = plan(points, T, params)
    assert result.kind == "grasp", result.reason
    _, _, closing, _ = tcp_axes(result)
    axis = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    assert abs(closing @ axis) < 0.05                   # closes across the bottle, not along it
    assert abs(result.grasp.width_m - 0.07) < 0.006
    assert_grasp_collision_free(result, scene, spec, points)


# ----------------------------------------------------------------------------- two views

CEREAL = (0.14, 0.05, 0.25)   # wide face 140 mm: wider than the 85 mm range


@pytest.mark.parametrize("yaw_deg", [25, -35])
def test_flat_box_wider_than_range_asks_tangent_view_then_grasps(params, spec, yaw_deg):
    yaw = np.radians(yaw_deg)
    scene = S.Scene([S.on_table(S.box(CEREAL), TH, yaw_rad=yaw)], TH)
    cam = S.orbit_pose((0, 0, TH + 0.12), 0.6, 20, 0)
    points, T = render(scene, cam)
    first = plan(points, T, params)
    assert first.kind == "next_view", first.reason
    view = first.next_view
    # By hand: the main plane is the wide face, vertical, along (cos yaw, sin yaw); the object frame's
    # Y is vertical and its Z is the horizontal direction from the sensor to Oc. On XOZ the face is
    # a line at alpha = angle(face, Z); d = 140 mm > 85 mm, so beta = alpha (tangent).
    face = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    oc = first.trace.frame.origin
    assert np.all(np.abs(oc[:2]) < 0.07)                        # Oc is on the box
    to_object = horizontal(oc - T[:3, 3])
    alpha = np.radians(min(angle_deg(face, to_object), 180 - angle_deg(face, to_object)))
    assert view.rule == "tangent"
    assert abs(np.degrees(view.beta_rad - alpha)) < 2.0
    # and the sensor really moved by beta about the vertical, onto the face's direction
    before, after = horizontal(T[:3, 3] - oc), horizontal(view.T_world_sensor[:3, 3] - oc)
    assert abs(angle_deg(before, after) - np.degrees(alpha)) < 2.0
    assert min(angle_deg(after, face), angle_deg(after, -face)) < 2.0
    y_axis = first.trace.frame.rotation[:, 1]                  # rotation about Y keeps the Y offset
    assert abs((view.T_world_sensor[:3, 3] - oc) @ y_axis - (T[:3, 3] - oc) @ y_axis) < 1e-6
    # the cloud from the new pose gives a grasp across the 50 mm side
    points2, T2 = render(scene, view.T_world_sensor, seed=1)
    second = plan(points2, T2, params, view_index=1)
    assert second.kind == "grasp", second.reason
    assert abs(second.grasp.width_m - CEREAL[1]) < 0.004
    assert abs(second.grasp.T_world_tcp[:3, 1] @ face) < 0.05  # closing across the wide faces
    assert_grasp_collision_free(second, scene, spec, points2)


def test_rotated_narrow_box_asks_perpendicular_view_then_grasps(params, spec):
    yaw = np.radians(25)
    size = (0.07, 0.05, 0.15)
    scene = S.Scene([S.on_table(S.box(size), TH, yaw_rad=yaw)], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.075), 0.5, 30, 0))
    first = plan(points, T, params)
    assert first.kind == "next_view", first.reason
    assert first.next_view.rule == "perpendicular"             # d = 70 mm < range: face it
    assert abs(np.degrees(first.next_view.beta_rad) - 25) < 2.5
    points2, T2 = render(scene, first.next_view.T_world_sensor, seed=2)
    second = plan(points2, T2, params, view_index=1)
    assert second.kind == "grasp", second.reason
    assert abs(second.grasp.width_m - size[0]) < 0.003
    assert_grasp_collision_free(second, scene, spec, points2)


def test_second_view_failure_is_no_grasp_naming_the_step(params):
    scene = S.Scene([S.on_table(S.box((0.20, 0.15, 0.10)), TH)], TH)   # wider than the range everywhere
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.05), 0.5, 30, 0))
    first = plan(points, T, params, view_index=0)
    last = plan(points, T, params, view_index=1)
    assert first.kind == "next_view"
    assert last.kind == "no_grasp" and last.next_view is None
    assert last.failed_step in {"E", "F", "G", "collision"} and last.reason.startswith(last.failed_step + ":")


# ----------------------------------------------------------------------------- two objects

def test_two_objects_grasps_one_not_the_gap(params, spec):
    left = S.on_table(S.cylinder(0.03, 0.14), TH, (-0.05, 0.0))
    right = S.on_table(S.box((0.05, 0.05, 0.12)), TH, (0.05, 0.02))
    scene = S.Scene([left, right], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.07), 0.5, 35, 5))
    result = plan(points, T, params)
    assert result.kind == "grasp", result.reason
    origin = result.grasp.T_world_tcp[:3, 3]
    near_left = np.hypot(origin[0] + 0.05, origin[1]) < 0.03
    near_right = np.hypot(origin[0] - 0.05, origin[1] - 0.02) < 0.035
    assert near_left != near_right                      # exactly one object, not the gap between
    assert result.grasp.width_m < 0.065                 # one object's width, not both
    assert_grasp_collision_free(result, scene, spec, points)


def test_no_object_on_the_table_is_no_grasp(params):
    points, T = render(S.Scene([], TH), S.orbit_pose((0, 0, TH), 0.5, 45, 0))
    result = plan(points, T, params)
    assert result.kind == "no_grasp" and result.failed_step == "A"


def test_table_height_is_detected_not_assumed(params):
    for height in (0.45, 1.0):
        scene = S.Scene([S.on_table(S.cylinder(0.03, 0.12), height)], height)
        points, T = render(scene, S.orbit_pose((0, 0, height + 0.06), 0.5, 35, 0))
        result = plan(points, T, params)
        assert result.kind == "grasp", result.reason
        assert abs(-result.trace.table_world.offset - height) < 0.004


# ----------------------------------------------------------------------------- robustness

HARSH = S.Noise(sigma_at_1m_m=0.012, dropout=0.10, grazing_cos=0.15, stray_points=3000)


@pytest.mark.parametrize("make, height", [(lambda: S.cylinder(0.03, 0.14), 0.07), (S.beer_bottle, 0.11)],
                         ids=["cylinder", "beer bottle"])
def test_harsh_noise_dropout_and_stray_points_still_grasp(params, spec, make, height):
    """3 mm depth noise at 0.5 m, 10 % dropout, 3000 stray points: still a sound grasp."""
    scene = S.Scene([S.on_table(make(), TH)], TH)
    points, T = S.render(scene, S.orbit_pose((0, 0, TH + height), 0.5, 35, 10), HARSH, seed=11)
    result = plan(points, T, params)
    assert result.kind == "grasp", result.reason
    assert result.grasp.width_m < 0.07 and abs(result.grasp.T_world_tcp[2, 1]) < 0.1
    assert_grasp_collision_free(result, scene, spec)   # vs the truth: raw points here scatter by 1 cm


def test_far_object_at_one_metre(params, spec):
    scene = S.Scene([S.on_table(S.sport_water_bottle(), TH)], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.12), 1.0, 30, 0))
    result = plan(points, T, params)
    assert result.kind == "grasp", result.reason
    assert abs(result.grasp.width_m - 0.072) < 0.006
    assert_grasp_collision_free(result, scene, spec, points)


def test_trace_keeps_every_intermediate(params, box_face_on):
    _, points, T = box_face_on
    trace = plan(points, T, params).trace
    for name in ("acquisition", "table_world", "object_world", "frame", "object_points", "contour_points", "contour",
                 "zone", "curve", "ranking", "xoz", "best_rectangle"):
        assert getattr(trace, name) is not None, name
    assert len(trace.candidates) >= 1 and trace.candidates[-1].outcome == "chosen"
    assert len(trace.curve.delta) == len(trace.curve) > 10       # the whole Fig. 5 curve
