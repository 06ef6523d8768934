"""Seeded random scenes (object, pose, table height, camera): every grasp is safe, most views succeed."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.services.planner.pipeline import plan

from . import scenes as S
from .conftest import assert_grasp_collision_free

OBJECTS = [
    lambda: S.box((0.06, 0.05, 0.15)), lambda: S.box((0.15, 0.06, 0.04)), lambda: S.cylinder(0.035, 0.15),
    lambda: S.cylinder(0.025, 0.10), S.ikea_cup, S.spray_bottle, S.sport_water_bottle, S.beer_bottle,
    S.mayonnaise_jar, S.oatmeal_crisp_box, lambda: S.box((0.04, 0.04, 0.04)), lambda: S.cylinder(0.04, 0.05),
]
ON_SIDE = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])
SCENES = 16


def random_scene(rng: np.random.Generator):
    k = int(rng.integers(len(OBJECTS)))
    lying = k in (0, 2, 3, 6, 7) and rng.random() < 0.3
    height = rng.uniform(0.6, 0.9)
    obj = S.on_table(OBJECTS[k](), height, xy=rng.uniform(-0.05, 0.05, 2), yaw_rad=rng.uniform(0, 2 * np.pi),
                     R=ON_SIDE if lying else None)
    cam = S.orbit_pose(obj.bounds.mean(axis=0), rng.uniform(0.4, 0.8), rng.uniform(20, 88), rng.uniform(-180, 180))
    return S.Scene([obj], height), cam


@pytest.fixture(scope="module")
def outcomes(params):
    rng = np.random.default_rng(2024)
    out = []
    for i in range(SCENES):
        scene, cam = random_scene(rng)
        points, T = S.render(scene, cam, seed=i)
        result = plan(points, T, params)
        if result.kind == "next_view":
            points, T = S.render(scene, result.next_view.T_world_sensor, seed=100 + i)
            result = plan(points, T, params, view_index=1)
        out.append((scene, points, result))
    return out


def test_every_random_grasp_is_collision_free(spec, outcomes):
    for scene, points, result in outcomes:
        assert result.kind in {"grasp", "no_grasp"}
        if result.kind == "grasp":
            assert result.grasp.opening_m <= 0.085 + 1e-9
            assert_grasp_collision_free(result, scene, spec, points)


def test_most_random_scenes_are_grasped_within_two_views(outcomes):
    grasped = sum(result.kind == "grasp" for _, _, result in outcomes)
    assert grasped >= 0.8 * len(outcomes), [r.reason for _, _, r in outcomes if r.kind != "grasp"]
