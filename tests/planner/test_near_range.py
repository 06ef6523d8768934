"""The object runs nearer than the sensor's minimum range: a wrist camera close to a bottle sees
nothing nearer than 0.35 m, so the bottle's cloud ends in a rim at that depth and its top is unseen.
Sized to what is left, the planner's first grasp puts the hand into the unseen top; refusing the
grasps with a part of the open hand nearer than the range next to the rim, it asks to see the object
again from farther back, where the whole bottle is seen and its grasp is sound on the true mesh.

A rim on a top face (its surface normals up) is not refused for: the face goes on level beyond the
range, as a tall box's top does from the survey view, and its first grasp there is sound.

The pure parts run on made points: the rim is the points within the band of the range; a point
counts as where the object may go on only when it is nearer than the range on a ray next to the
rim's, and not where the sensor saw farther along its ray; a rim's normals face up or not; a hole
counts only where the table should be seen (within range, off grazing angles, not beyond its far edge).

From closer still, a jar is wholly nearer than the range: step A finds the table and nothing on it.
A hole of pixels returning nothing where the table should be seen says something is there; the plan
asks for the same view from farther back instead of giving up, and there the jar is grasped; from an
unorganised cloud of the same pixels too, once its rays are put back on the sensor's grid (rays
that keep no grid give no image). A bare table whose driver sends inf for "no return" is no grasp,
not a hole.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tests.planner.scenes import pixel_rays
from tests.planner.test_first_view_tall_objects import first_view
from zgrasp.bench.cameras import delivered
from zgrasp.bench.grasp_check import TrueObject
from zgrasp.bench.offline import Evaluator, _judge
from zgrasp.bench.raycast import orbit_pose
from zgrasp.services.planner.acquire import acquire
from zgrasp.services.planner.collision import box_grid
from zgrasp.services.planner.field_of_view import (
    facing_up_share,
    largest_unseen_table_hole,
    near_range_rim,
    near_the_rim,
    organised_from_rays,
    pinhole,
    rays,
    seen_past,
)
from zgrasp.services.planner.plane import Plane

RANGE, BAND, PAD = 0.35, 0.01, 0.03
CLOSE_M, ELEVATION_DEG, AZIMUTH_DEG = 0.37, 65.0, 30.0     # the camera's distance to a point 5 cm up the bottle


@pytest.fixture(scope="module")
def evaluator() -> Evaluator:
    return Evaluator()


def test_the_rim_is_the_points_within_the_band_beyond_the_range():
    points = np.array([[0.0, 0.0, 0.351], [0.01, 0.0, 0.359], [0.0, 0.02, 0.361], [0.0, 0.0, 0.5]])
    assert near_range_rim(points, RANGE, BAND).tolist() == points[:2].tolist()


def test_a_point_counts_only_nearer_than_the_range_and_next_to_the_rims_rays():
    rim = np.array([[0.0, 0.0, 0.352], [0.02, 0.0, 0.355]])
    points = np.array([
        [0.0, 0.0, 0.30],        # on the rim's ray, nearer than the range
        [0.011, 0.0, 0.25],      # on a ray within the pad of the rim's
        [0.0, 0.0, 0.40],        # beyond the range: the sensor sees there
        [0.2, 0.0, 0.30],        # nearer, but on a ray far from the rim's
        [0.0, 0.0, -0.05],       # behind the camera
    ])
    assert near_the_rim(cKDTree(rays(rim)), RANGE, BAND, PAD, points).tolist() == [True, True, False, False, True]


def test_only_where_the_sensor_saw_farther_is_free():
    cloud = pixel_rays(64, 48, 60.0) * 0.5                   # a wall 0.5 m away ...
    cloud[:, :20] = np.nan                                   # ... with no return on the left
    camera = pinhole(cloud)
    rays_at = pixel_rays(64, 48, 60.0)
    points = np.array([rays_at[24, 40] * 0.3, rays_at[24, 40] * 0.6, rays_at[24, 5] * 0.3, [0.0, 0.0, -0.1]])
    assert seen_past(camera, cloud[..., 2], points).tolist() == [True, False, False, False]


def test_a_rim_facing_up_lies_on_a_top_face():
    up = np.array([0.0, 0.0, 1.0])
    normals = np.array([[0.0, 0.0, -1.0], [0.1, 0.0, 0.995], [1.0, 0.0, 0.0], [0.0, 0.6, 0.8]])
    assert facing_up_share(normals, up, 0.9) == 0.5
    assert facing_up_share(np.zeros((0, 3)), up, 0.9) == 0.0


def test_a_box_grid_spans_the_box_at_most_the_spacing_apart():
    box = np.array([[0.0, -0.01, 0.0], [0.02, 0.01, 0.07]])
    grid = box_grid(box, 0.03)
    assert grid.min(axis=0).tolist() == box[0].tolist() and grid.max(axis=0).tolist() == box[1].tolist()
    for k in range(3):
        steps = np.diff(np.unique(grid[:, k]))
        assert len(steps) >= 1 and steps.max() <= 0.03 + 1e-12


def close_view(evaluator: Evaluator, name: str, seed: int):
    spec, T_object, world = evaluator.place(name, seed)
    scene = [*evaluator.table_meshes(), world]
    eye = orbit_pose(T_object[:3, 3] + [0.0, 0.0, 0.05], CLOSE_M, ELEVATION_DEG, AZIMUTH_DEG)
    points, T = evaluator.cloud(scene, eye, seed, 0)
    return points, T, scene, TrueObject.from_mesh(spec.visual_mesh(), T_object, 5000, seed=1)


def nearest_object_depth(points: np.ndarray, T: np.ndarray, params) -> float:
    return float(points.reshape(-1, 3)[acquire(points, T, params).object_point_index, 2].min())


def test_a_bottle_seen_from_close_is_not_grasped_by_its_unseen_top(evaluator):
    seed = 1000
    points, T, scene, truth = close_view(evaluator, "beer_bottle", seed)
    params, plan = evaluator.planner_params, evaluator.planners["multi_approach"]
    assert nearest_object_depth(points, T, params) < params.sensor_min_range_m + params.near_range_band_m
    before = plan(points, T, params.model_copy(update={"near_range_min_points": 0}), 0, 0)
    assert before.kind == "grasp", before.reason
    assert "hits the object" in _judge(evaluator, before.ranked_grasps[0], truth).verdict
    result = plan(points, T, params, 0, 0)
    assert any("nearer than the sensor's minimum range" in c.outcome for c in result.trace.candidates)
    assert result.kind == "next_view" and result.next_view.rule == "recentred", result.reason
    points, T = evaluator.cloud(scene, result.next_view.T_world_sensor, seed, 1)
    assert nearest_object_depth(points, T, params) > params.sensor_min_range_m + params.near_range_band_m
    second = plan(points, T, params, 1, 0)
    assert second.kind == "grasp", second.reason
    verdict = _judge(evaluator, second.ranked_grasps[0], truth)
    assert verdict.sound, verdict.detail


def test_a_box_whose_top_face_the_range_cuts_is_grasped_from_the_first_view(evaluator):
    points, T, _, truth = first_view(evaluator, "oatmeal_box", 0)      # the survey view: 28 cm tall, its top at 0.35 m
    params, plan = evaluator.planner_params, evaluator.planners["multi_approach"]
    assert nearest_object_depth(points, T, params) < params.sensor_min_range_m + params.near_range_band_m
    walls_only = plan(points, T, params.model_copy(update={"near_range_top_face_share": 2.0}), 0, 0)
    assert walls_only.kind == "next_view", walls_only.reason          # the rim taken for a wall's: refused
    result = plan(points, T, params, 0, 0)
    assert result.kind == "grasp", result.reason
    verdict = _judge(evaluator, result.ranked_grasps[0], truth)
    assert verdict.sound, verdict.detail


def test_a_hole_counts_only_where_the_table_should_be_seen():
    shape = (48, 64)
    rays_at = pixel_rays(shape[1], shape[0], 60.0)
    normal = np.array([0.0, -0.5, -1.0]) / np.linalg.norm([0.0, -0.5, -1.0])   # a table tilted away up the image
    offset = 0.6 * -normal[2]                                   # 0.6 m away along the optical axis
    table = Plane(normal, offset, 0)
    depth = -offset / (rays_at @ normal)                        # where each ray meets it
    cloud = rays_at * depth[..., None]
    cloud[20:30, 25:40] = np.nan                                # something nearer than the range: 150 pixels
    cloud[0:6] = np.nan                                         # beyond the table's far edge: nothing returns
    cloud[40, 50] = cloud[35, 10] = np.nan                      # dropouts
    camera = pinhole(cloud)
    hole, expected = largest_unseen_table_hole(cloud, camera, table, RANGE, 2.0, 0.3, BAND)
    assert hole == 150 and 41 * 64 <= expected <= 42 * 64      # the top rows beyond the farthest return: not expected
    assert largest_unseen_table_hole(cloud, camera, table, RANGE, 0.4, 0.3, BAND)[1] == 0   # beyond range
    grazing = largest_unseen_table_hole(cloud, camera, table, RANGE, 2.0, 0.99, BAND)
    assert grazing[1] < expected and grazing[0] < hole          # only rays near the table's normal count


def test_an_unorganised_cloud_is_put_back_on_its_image():
    shape = (48, 64)
    cloud = pixel_rays(shape[1], shape[0], 60.0) * np.random.default_rng(0).uniform(0.5, 0.9, shape)[..., None]
    cloud[:3] = np.nan                                          # no return along the top: the image starts below
    cloud[20:30, 25:40] = cloud[:, 60:] = np.nan                # a hole, and no return at the right
    image, camera = organised_from_rays(delivered(cloud, True, 3).astype(np.float64), 10_000, 0.1, 0.95)
    np.testing.assert_array_equal(image, cloud[3:, :60])        # the returns' extent, every pixel in its place
    np.testing.assert_allclose(camera, pinhole(cloud[3:, :60]), atol=1e-12)
    assert organised_from_rays(delivered(cloud, True, 3), 45 * 60 - 1, 0.1, 0.95) is None   # over the image size given
    flat = delivered(cloud, True, 3).astype(np.float64)
    flat[:, :2] += np.random.default_rng(1).normal(0.0, 1e-3, (len(flat), 2)) * flat[:, 2:]   # rays off any grid
    assert organised_from_rays(flat, 10_000, 0.1, 0.95) is None


def test_a_jar_wholly_nearer_than_the_range_is_looked_at_again_from_farther_back(evaluator):
    seed = 6
    spec, T_object, world = evaluator.place("mayo_jar", seed)
    scene = [*evaluator.table_meshes(), world]
    truth = TrueObject.from_mesh(spec.visual_mesh(), T_object, 5000, seed=1)
    eye = orbit_pose(T_object[:3, 3] + [0.0, 0.0, 0.05], 0.33, 85.0, AZIMUTH_DEG)   # the jar's top 0.3 m away
    points, T = evaluator.cloud(scene, eye, seed, 0)
    params, plan = evaluator.planner_params, evaluator.planners["multi_approach"]
    before = plan(points, T, params.model_copy(update={"near_range_hole_min_share": 0.0}), 0, 0)
    assert before.kind == "no_grasp" and before.reason.startswith("A: no object"), before.reason
    result = plan(points, T, params, 0, 0)
    assert result.kind == "next_view" and result.next_view.rule == "backed_off", result.reason
    assert "nearer than the sensor's minimum range" in result.reason
    np.testing.assert_allclose(result.next_view.T_world_sensor[:3, 3] - T[:3, 3],
                               -params.near_range_back_off_m * T[:3, 2], atol=1e-12)
    last = plan(points, T, params, 1, 0)
    assert last.kind == "no_grasp" and "nearer than the sensor's minimum range" in last.reason
    unorganised = plan(delivered(points, True, seed), T, params, 0, 0)   # the valid pixels alone, shuffled
    assert unorganised.kind == "next_view" and unorganised.next_view.rule == "backed_off", unorganised.reason
    points, T = evaluator.cloud(scene, result.next_view.T_world_sensor, seed, 1)
    second = plan(points, T, params, 1, 0)
    assert second.kind == "grasp", second.reason
    verdict = _judge(evaluator, second.ranked_grasps[0], truth)
    assert verdict.sound, verdict.detail


def test_a_bare_table_with_infinite_returns_here_and_there_is_no_grasp_not_a_view_farther_back(evaluator):
    u, v = np.meshgrid(np.linspace(-0.5, 0.5, 64), np.linspace(-0.4, 0.4, 48))
    table = np.stack([u, v, np.ones_like(u)], axis=-1) * 0.6
    table[np.random.default_rng(0).random(table.shape[:2]) < 0.1] = np.inf    # a driver's "no return" as inf
    T = evaluator.survey_pose()
    plan = lambda params: evaluator.planners["multi_approach"](table.astype(np.float32), T, params, 0, 0)  # noqa: E731
    result = plan(evaluator.planner_params.model_copy(update={"closer_view_distance_m": 0.0}))
    assert result.kind == "no_grasp" and result.reason.startswith("A: no object"), result.reason
    closer = plan(evaluator.planner_params)    # nothing on a table 0.6 m away: the same view closer, never farther back
    assert closer.kind == "next_view" and closer.next_view.rule == "closer", closer.reason
    assert pinhole(table)[0, 0] == pytest.approx(1.0 / 63.0, rel=1e-6)   # fitted on the finite pixels only
