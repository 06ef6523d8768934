"""Each step of the paper on inputs whose answer is known exactly."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.common.config import ConfigError, load_params
from zgrasp.common.geometry import transform_points
from zgrasp.common.gripper import GripperSpec
from zgrasp.services.planner.acquire import central_cluster, voxel_downsample
from zgrasp.services.planner.balance import SearchCurve, XozBalance, angle_between_lines, force_balance_xoy, rank_rectangles
from zgrasp.services.planner.collision import check_grasp, gripper_boxes, points_inside_boxes
from zgrasp.services.planner.contour import concave_hull
from zgrasp.services.planner.frames import ObjectFrame
from zgrasp.services.planner.grasp_pose import GraspGeometry, tcp_pose
from zgrasp.services.planner.params import PlannerParams
from zgrasp.services.planner.pipeline import collision_free_grasp, y_sorted
from zgrasp.services.planner.plane import Plane, RansacSettings, ransac_plane
from zgrasp.services.planner.zone import Zone, extreme_crossings, graspable_zone, scan_lines


def filled(polygon_mask, spacing, extent, rng):
    """Random points at about ``spacing`` over ``extent`` kept where ``polygon_mask(x, y)``."""
    n = int((extent[1] - extent[0]) * (extent[3] - extent[2]) / spacing ** 2)
    p = np.column_stack([rng.uniform(extent[0], extent[1], n), rng.uniform(extent[2], extent[3], n)])
    return p[polygon_mask(p[:, 0], p[:, 1])]


def l_shape(x, y):
    """An L: 60 mm wide for y < 40 mm, 20 mm wide above (up to 120 mm)."""
    return (x >= 0) & (y >= 0) & (y <= 0.12) & ((x <= 0.06) & (y <= 0.04) | (x <= 0.02))


# ----------------------------------------------------------------------------- A

def test_voxel_downsample_keeps_every_point_once():
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 0.05, (5000, 3))
    v = voxel_downsample(pts, 0.01)
    assert v.counts.sum() == len(pts) and len(v.centroids) <= 125
    np.testing.assert_allclose(v.centroids[v.of_point[:10]] // 0.01, pts[:10] // 0.01)


def test_stray_voxels_have_no_neighbours():
    rng = np.random.default_rng(8)
    sheet = np.column_stack([rng.uniform(0, 0.1, (4000, 2)), np.full(4000, 0.5)])
    stray = np.array([[0.05, 0.05, 0.53], [0.2, 0.2, 0.6]])
    v = voxel_downsample(np.concatenate([sheet, stray]), 0.003)
    assert np.all(v.neighbours[v.of_point[-2:]] == 0)
    assert np.median(v.neighbours[v.of_point[:-2]]) >= 7


def test_stray_points_do_not_reach_the_object(params):
    from zgrasp.services.planner.acquire import acquire

    from . import scenes as S
    from .conftest import TABLE_HEIGHT as TH

    scene = S.Scene([S.on_table(S.cylinder(0.03, 0.14), TH)], TH)
    clean, T = S.render(scene, S.orbit_pose((0, 0, TH + 0.07), 0.5, 35, 10), S.Noise(stray_points=0), seed=3)
    noisy, _ = S.render(scene, S.orbit_pose((0, 0, TH + 0.07), 0.5, 35, 10), S.Noise(stray_points=5000), seed=3)
    a, b = acquire(clean, T, params), acquire(noisy, T, params)
    assert abs(len(b.object_voxels) - len(a.object_voxels)) < 0.03 * len(a.object_voxels)


def test_central_cluster_is_nearest_the_optical_axis():
    blob = np.random.default_rng(2).normal(size=(200, 3)) * 0.01
    pts = np.concatenate([blob + [0.1, 0, 0.6], blob + [-0.02, 0.01, 0.6], blob + [0, 0, 0.4]][:2])
    labels = np.repeat([0, 1], 200)
    assert central_cluster(pts, labels, 30) == 1
    assert central_cluster(pts, labels, 300) == -1


def test_ransac_finds_the_plane_and_repeats_with_its_seed():
    rng = np.random.default_rng(3)
    plane_pts = np.column_stack([rng.uniform(-0.5, 0.5, (3000, 2)), 0.7 + rng.normal(0, 0.001, 3000)])
    clutter = rng.uniform([-0.5, -0.5, 0.7], [0.5, 0.5, 1.0], (3000, 3))
    pts = np.concatenate([plane_pts, clutter])
    settings = RansacSettings(0.005, 400, 32, 0.999, seed=5)
    a = ransac_plane(pts, settings, normal_prior=np.array([0, 0, 1.0]), min_prior_cos=0.9)
    b = ransac_plane(pts, settings, normal_prior=np.array([0, 0, 1.0]), min_prior_cos=0.9)
    assert a.normal[2] > 0.999 and abs(-a.offset - 0.7) < 0.001
    np.testing.assert_array_equal(a.normal, b.normal)


def test_ransac_respects_the_normal_prior():
    rng = np.random.default_rng(4)
    wall = np.column_stack([rng.uniform(-0.5, 0.5, 5000), np.zeros(5000), rng.uniform(0, 1, 5000)])
    floor = np.column_stack([rng.uniform(-0.5, 0.5, (2500, 2)), np.zeros(2500)])
    plane = ransac_plane(np.concatenate([wall, floor]), RansacSettings(0.005, 400, 32, 0.999, 0),
                         normal_prior=np.array([0, 0, 1.0]), min_prior_cos=0.9)
    assert plane.normal[2] > 0.99                # the smaller horizontal plane, not the wall


# ----------------------------------------------------------------------------- D, E

def test_scan_lines_follow_eq2():
    y = scan_lines(-0.01, 0.0105, 0.002)
    np.testing.assert_allclose(y, -0.01 + 0.002 * np.arange(11))


def test_crossings_keep_leftmost_and_rightmost():
    # a "U" seen as boundary segments: two outer walls and an inner notch
    square = np.array([[0, 0], [0.06, 0], [0.06, 0.05], [0.04, 0.05], [0.04, 0.02], [0.02, 0.02], [0.02, 0.05],
                       [0, 0.05]])
    segments = np.stack([square, np.roll(square, -1, axis=0)], axis=1)
    left, right = extreme_crossings(segments, np.array([0.01, 0.03, 0.06]))
    np.testing.assert_allclose(left[:2], [0.0, 0.0])
    np.testing.assert_allclose(right[:2], [0.06, 0.06])   # 4 crossings at y = 0.03: the outer two kept
    assert np.isnan(left[2])                              # beyond the contour


def test_concave_hull_follows_a_concave_outline():
    rng = np.random.default_rng(5)
    pts = filled(l_shape, 0.0015, (0, 0.06, 0, 0.12), rng)
    contour = concave_hull(pts, 0.003, 0.009, 2)
    zone = graspable_zone(contour.segments, 0.002, 1.0)
    low, high = (zone.y > 0.005) & (zone.y < 0.035), (zone.y > 0.05) & (zone.y < 0.115)
    assert np.all(np.abs(zone.width[low] - 0.06) < 0.002)
    assert np.all(np.abs(zone.width[high] - 0.02) < 0.002)   # the convex hull would be much wider here


@pytest.mark.parametrize("spacing", [0.0006, 0.0016])
def test_concave_hull_does_not_depend_on_point_density(spacing):
    """Point counts 7x apart (finer than the hull cell) give the same widths within 2 mm."""
    rng = np.random.default_rng(6)
    reference = concave_hull(filled(l_shape, 0.001, (0, 0.06, 0, 0.12), rng), 0.003, 0.009, 2)
    contour = concave_hull(filled(l_shape, spacing, (0, 0.06, 0, 0.12), rng), 0.003, 0.009, 2)
    y = np.arange(0.004, 0.116, 0.004)
    y = y[np.abs(y - 0.04) > 0.005]                          # away from the L's step
    a = np.diff(extreme_crossings(reference.segments, y), axis=0)[0]
    b = np.diff(extreme_crossings(contour.segments, y), axis=0)[0]
    assert np.all(np.abs(a - b) < 0.002)


def test_isolated_stray_points_do_not_widen_the_hull():
    rng = np.random.default_rng(7)
    pts = filled(lambda x, y: (x >= 0) & (x <= 0.05) & (y >= 0) & (y <= 0.1), 0.0015, (0, 0.05, 0, 0.1), rng)
    stray = np.array([[0.075, 0.05], [-0.03, 0.02]])
    zone = graspable_zone(concave_hull(np.concatenate([pts, stray]), 0.003, 0.009, 2).segments, 0.002, 1.0)
    assert np.nanmax(zone.width) < 0.052


# ----------------------------------------------------------------------------- F

def synthetic_zone(k_right: float, n: int = 60, step: float = 0.002, gap: slice | None = None) -> Zone:
    y = np.arange(n) * step
    left, right = np.zeros(n), 0.05 + k_right * y
    ok = np.ones(n, bool)
    if gap is not None:
        ok[gap] = False
    return Zone(y, left, right, ok)


def test_force_balance_delta_is_the_angle_between_the_sides():
    curve = force_balance_xoy(synthetic_zone(0.1), 0.022, 0.002)
    np.testing.assert_allclose(curve.delta, np.arctan(0.1), atol=1e-9)
    assert len(curve) == 60 - 12 + 1                        # from ymin to ymax - w_hand
    np.testing.assert_allclose(curve.k_left, 0, atol=1e-9)
    np.testing.assert_allclose(curve.b_right, 0.05, atol=1e-9)


def test_force_balance_skips_rectangles_over_a_gap_and_ranks_by_delta():
    zone = synthetic_zone(0.0, gap=slice(20, 22))
    curve = force_balance_xoy(zone, 0.022, 0.002)
    starts = set(curve.start.tolist())
    assert not any(s <= 21 and s + 11 >= 20 for s in starts)
    zone.right[40:] += np.arange(20) * 0.001                 # bend the top: worse balance there
    curve = force_balance_xoy(zone, 0.022, 0.002)
    order = rank_rectangles(curve, 0.0005, 100)
    assert curve.delta[order[0]] == pytest.approx(0, abs=1e-9)
    assert np.all(np.diff(curve.delta[order][curve.delta[order] > 1e-6]) >= 0)


def test_angle_between_vertical_lines_is_finite():
    assert angle_between_lines(np.array([0.0]), np.array([0.0]))[0] == 0
    assert angle_between_lines(np.array([1e6]), np.array([-1e6]))[0] == pytest.approx(0, abs=1e-5)


# ----------------------------------------------------------------------------- collision

def test_collision_boxes_detect_points_and_table():
    spec = GripperSpec()
    boxes = gripper_boxes(spec, 0.06)
    inside_pad = np.array([[0.0, 0.035, 0.0]])
    between_pads = np.array([[0.0, 0.0, 0.0]])
    assert points_inside_boxes(inside_pad, boxes, 0.0).all()
    assert not points_inside_boxes(between_pads, boxes, 0.0).any()
    table = Plane(np.array([0, 0, 1.0]), -0.7, 0)
    T = np.eye(4)
    T[:3, 3] = [0, 0, 0.9]
    free = check_grasp(T, between_pads + [0, 0, 0.9], table, spec, 0.06, 0.1, 0.001, 0.004)
    assert free.free
    T[2, 3] = 0.71                                           # pad tips 10 mm below the table top
    assert not check_grasp(T, np.zeros((0, 3)), table, spec, 0.06, 0.1, 0.001, 0.004).free
    T[2, 3] = 0.9
    assert not check_grasp(T, inside_pad + [0, 0, 0.9], table, spec, 0.06, 0.1, 0.001, 0.004).free


@pytest.mark.parametrize("turn_deg", [0.0, 30.0, 45.0, 70.0])
def test_a_point_in_a_grown_palm_corner_collides_however_the_hand_is_turned(turn_deg):
    """The obstacles' slice along the object's Y (``SortedObstacles.within``) holds every point the
    hand's boxes, grown by the points' clearance, can hold: one just inside a corner of the palm
    (the widest box both ways), the hand closing at ``turn_deg`` to the object's X, is found (the
    slice once grew the turned hand's reach by the clearance once instead of along both of the
    hand's axes, and missed a point there at 30 to 70 degrees)."""
    p = PlannerParams()
    frame = ObjectFrame(np.zeros(3), np.eye(3), False)
    turn = np.radians(turn_deg)
    geometry = GraspGeometry(np.zeros(2), np.array([np.cos(turn), np.sin(turn)]), 0.04, 0.04, 0.06)
    palm = gripper_boxes(p.gripper, geometry.opening_m)[2]                        # TCP frame
    corner = np.array([palm[0, 0], palm[1, 1], palm[:, 2].mean()]) + 0.95 * p.point_clearance_m * np.array([-1, 1, 0])
    T = tcp_pose(frame, geometry, 0.0)
    point = transform_points(T, corner[None])
    table = Plane(np.array([0, 0, 1.0]), 1.0, 0)                                   # 1 m below: never in the way
    curve = SearchCurve(np.zeros(1, int), 1, np.zeros(1), *np.zeros((4, 1)), np.zeros(1))
    xoz = XozBalance(np.zeros((0, 3)), np.zeros((0, 3)), 0.0, 0.0)
    assert not check_grasp(T, point, table, p.gripper, geometry.opening_m, p.approach_distance_m,
                           p.point_clearance_m, p.table_gap_m).free
    found = collision_free_grasp(frame, curve, None, 0, xoz, y_sorted(point, frame), table, p, np.zeros(1), geometry)
    assert found == "1 observed points inside the hand"


# ----------------------------------------------------------------------------- params

def test_params_default_to_the_gripper_spec():
    spec = GripperSpec(max_opening_m=0.1, pad_width_m=0.03)
    p = PlannerParams.from_gripper(spec)
    assert p.grasp_range_m == 0.1 and p.hand_width_m == 0.03
    assert PlannerParams(grasp_range_m=0.07).grasp_range_m == 0.07


def test_params_load_from_toml_and_overrides(tmp_path):
    path = tmp_path / "planner.toml"
    path.write_text("voxel_size_m = 0.004\nxoz_diff_max_m = 0.005\n")
    p = load_params(PlannerParams, path, ["xoz_diff_max_m=0.002"])
    assert p.voxel_size_m == 0.004 and p.xoz_diff_max_m == 0.002
    with pytest.raises(ConfigError):
        load_params(PlannerParams, None, ["voxel_size=0.004"])   # unknown name
    with pytest.raises(ConfigError):
        load_params(PlannerParams, None, ["voxel_size_m=-1"])
