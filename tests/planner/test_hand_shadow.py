"""The open hand in the object's shadow (``services/planner/shadow.py``): the hidden back checked
pixel by pixel. The modelled back is a few hundred observed points pushed along their rays; where
the sensor's returns are sparse (a tall box's top seen at a grazing angle returns about one pixel in
ten), a finger fits between those points and comes down into the object's unseen part. Each pixel
says what its ray saw: a sample is free when the return there lies beyond it, and in the object's
shadow when a nearby object return lies in front of it."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.bench.raycast import orbit_pose, render_sim_like
from zgrasp.services.planner.shadow import in_object_shadow, least_within, shadow_image
from zgrasp.services.sim.params import load_sim_params

from . import scenes as S
from . import shapes as P

FOCAL_PX, CENTRE_PX = 400.0, (60.0, 80.0)   # the synthetic image's pinhole: 160 x 120 pixels


def synthetic_cloud(wall_depth_m: float, table_depth_m: float, dropped: float, seed: int = 0):
    """An organised cloud of a wall (columns 60-99, rows 30-89, ``wall_depth_m`` away) in front of
    a table plane ``table_depth_m`` away, ``dropped`` of the wall's pixels returning nothing; the
    wall's flat pixel indices."""
    rows, cols = np.mgrid[0:120, 0:160]
    depth = np.full(rows.shape, table_depth_m)
    wall = (cols >= 60) & (cols < 100) & (rows >= 30) & (rows < 90)
    depth[wall] = wall_depth_m
    points = np.stack([(cols - CENTRE_PX[1]) / FOCAL_PX * depth, (rows - CENTRE_PX[0]) / FOCAL_PX * depth, depth], -1)
    lost = wall & (np.random.default_rng(seed).random(rows.shape) < dropped)
    points[lost] = np.nan
    return points, np.flatnonzero(wall & ~lost)


def on_ray(row: float, col: float, depth_m: float) -> np.ndarray:
    return np.array([(col - CENTRE_PX[1]) / FOCAL_PX * depth_m, (row - CENTRE_PX[0]) / FOCAL_PX * depth_m, depth_m])


def test_behind_the_wall_is_shadow_and_beside_it_is_free():
    points, wall = synthetic_cloud(0.5, 0.9, dropped=0.0)
    image = shadow_image(points, wall, gap_px=2, on_grid_tolerance=0.1, min_on_grid_share=0.95)
    samples = np.array([on_ray(60, 80, 0.55),     # behind the wall, within the depth
                        on_ray(60, 80, 0.48),     # in front of it
                        on_ray(60, 80, 0.75),     # behind it, deeper than the back may run
                        on_ray(60, 58, 0.55),     # beside it, where the table is seen beyond: free
                        on_ray(60, 80, 0.503)])   # on its surface, within the noise
    assert in_object_shadow(image, samples, 0.005, 0.2).tolist() == [True, False, False, False, False]


def test_a_dropped_pixel_counts_its_neighbours_and_an_unorganised_cloud_gives_the_same():
    points, wall = synthetic_cloud(0.5, 0.9, dropped=0.6, seed=3)
    lost = np.flatnonzero(np.isnan(points[..., 2]))
    rows, cols = np.divmod(lost, 160)
    samples = np.stack([on_ray(r, c, 0.56) for r, c in zip(rows, cols)])
    organised = shadow_image(points, wall, 2, 0.1, 0.95)
    inside = in_object_shadow(organised, samples, 0.005, 0.2)
    assert inside.mean() > 0.99, "a ray the sensor dropped on the wall is still behind it"
    flat = points.reshape(-1, 3)
    valid = np.flatnonzero(np.isfinite(flat[:, 2]))
    order = np.random.default_rng(1).permutation(len(valid))
    unorganised = flat[valid[order]]
    object_rows = np.flatnonzero(np.isin(valid[order], wall))
    image = shadow_image(unorganised, object_rows, 2, 0.1, 0.95)
    assert image is not None
    assert np.array_equal(in_object_shadow(image, samples, 0.005, 0.2), inside)
    beside = np.stack([on_ray(60, c, 0.56) for c in (50, 55, 105, 110)])
    assert not in_object_shadow(image, beside, 0.005, 0.2).any()


def grazing_views():
    """A tall box (66 x 190 x 280 mm, a cereal box) seen from a few centimetres above its top, the
    top at a grazing angle, with the sim camera's noise and dropout."""
    sim = load_sim_params()
    for yaw in (0.0, 0.2):
        scene = S.Scene([S.on_table(S.box((0.066, 0.19, 0.28)), P.TH, yaw_rad=yaw)], P.TH)
        for azimuth in (20, 35, 50):
            for seed in (0, 1):
                T_sensor = orbit_pose((0.0, 0.0, P.TH + 0.14), 0.6, 19.0, azimuth)
                yield scene, *render_sim_like(scene.meshes(), T_sensor, sim, seed=seed)


def into_the_box(result, scene, spec, points) -> bool | None:
    """Whether the plan's grasp puts the open hand into the true box (None: no grasp)."""
    if result.kind != "grasp":
        return None
    return any("inside the true mesh" in why for why in P.grasp_problems(result.grasp, scene, spec, result, points))


def test_a_finger_no_longer_comes_down_into_a_tall_boxs_grazing_top(params, spec):
    if P.PLANNER != "multi_approach":
        pytest.skip("the pixel check of the hidden back is the default planner's")
    unchecked = params.model_copy(update={"hand_shadow_min_samples": 0})
    before, after = [], []
    for scene, points, T in grazing_views():
        before.append(into_the_box(P.plan(points, T, unchecked), scene, spec, points))
        after.append(into_the_box(P.plan(points, T, params), scene, spec, points))
    assert before.count(True) >= 5, f"only {before.count(True)} of 12 views put the hand into the box unchecked"
    assert after.count(True) <= 1, f"{after.count(True)} of 12 grasps still put the hand into the box"
    kept = [a is False for b, a in zip(before, after) if b is False]
    assert all(kept), "a grasp clear of the box without the check was lost with it"


def test_the_nearby_pixels_least_depth_is_scipys_minimum_filter():
    from scipy.ndimage import minimum_filter

    rng = np.random.default_rng(0)
    for shape in [(7, 9), (40, 33), (1, 5), (120, 200)]:
        image = rng.random(shape)
        image[rng.random(shape) < 0.5] = np.inf
        for radius in (0, 1, 2, 3):
            expected = minimum_filter(image, size=2 * radius + 1, mode="constant", cval=np.inf)
            assert np.array_equal(least_within(image, radius), expected), (shape, radius)
