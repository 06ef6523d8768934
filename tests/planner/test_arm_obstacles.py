"""A plan's obstacles for the arm's moves: what step A found standing on the table (issue 8).

The arm plans its free moves (to a pre-grasp, to a next view) clear of them. They are the object
and every other cluster that stands on the table, one voxel per ``arm_obstacle_voxel_m`` cube, in
the world frame; a cluster floating above the table is the robot's own arm seen by its camera and
is left out, or every move would meet the arm's own image.
"""

from __future__ import annotations

import numpy as np

from zgrasp.common.messages import GraspPlan, NextView, PointCloud
from zgrasp.common.messages.codec import decode_any, encode
from zgrasp.services.planner.multi_approach import MultiApproachPlanner
from zgrasp.services.planner.pipeline import plan as paper_plan
from zgrasp.services.planner.service import to_reply

from . import scenes as S
from .conftest import TABLE_HEIGHT as TH
from .conftest import render

FLOAT_GAP_M = 0.12   # the "arm link": a bar this far above the table


def scene_with_a_floating_bar():
    can = S.on_table(S.cylinder(0.03, 0.10), TH)
    box = S.on_table(S.box((0.05, 0.05, 0.12)), TH, xy=(0.0, 0.12))
    bar = S.box((0.05, 0.25, 0.05))
    bar.apply_translation([0.0, -0.16, TH + FLOAT_GAP_M + 0.025])
    scene = S.Scene([can, box, bar], TH)
    return scene, *render(scene, S.orbit_pose((0, 0, TH + 0.05), 0.65, 60, 0), seed=0)


def inside(points: np.ndarray, mesh, margin_m: float) -> np.ndarray:
    lo, hi = mesh.bounds
    return np.all((points >= lo - margin_m) & (points <= hi + margin_m), axis=1)


def test_the_obstacles_are_what_stands_on_the_table_not_what_floats_above_it(params):
    scene, points, T = scene_with_a_floating_bar()
    result = MultiApproachPlanner(points, T, params, 0, 0).run()
    acq = result.trace.acquisition
    assert len(np.bincount(acq.cluster_labels)) >= 3          # the can, the box and the bar were all seen
    obstacles = result.trace.obstacles_world(params)
    assert obstacles.dtype == np.float32 and 0 < len(obstacles) <= params.arm_obstacle_max_points
    can, box, bar = scene.objects
    margin = params.arm_obstacle_voxel_m   # a voxel centroid of noisy depth, up to a cube off the surface
    on_can, on_box, on_bar = (inside(obstacles, m, margin) for m in (can, box, bar))
    assert on_can.sum() >= 10 and on_box.sum() >= 10
    assert not on_bar.any()
    assert np.all(on_can | on_box)
    cubes = np.floor(obstacles / params.arm_obstacle_voxel_m).astype(int)
    assert len(np.unique(cubes, axis=0)) == len(obstacles)      # one voxel per cube


def test_grasps_and_next_views_carry_the_obstacles_over_the_wire(params):
    _, points, T = scene_with_a_floating_bar()
    cloud = PointCloud(points=points.astype(np.float32), T_world_sensor=T.tolist(), seq=7)
    for result in (MultiApproachPlanner(points, T, params, 0, 0).run(),
                   paper_plan(points, T, params.model_copy(update={"max_views": 2}), view_index=0)):
        reply = to_reply(result, cloud)
        assert isinstance(reply, (GraspPlan, NextView))
        back = decode_any(*encode(reply), (GraspPlan, NextView))
        assert np.array_equal(back.obstacles, result.trace.obstacles_world(params))
        assert np.array_equal(result.obstacles, back.obstacles) and "obstacles" in result.timing_ms   # timed as planning
        assert len(back.obstacles) > 0


def test_no_obstacles_sent_when_asked_for_none(params):
    _, points, T = scene_with_a_floating_bar()
    none = params.model_copy(update={"arm_obstacle_max_points": 0})
    result = MultiApproachPlanner(points, T, none, 0, 0).run()
    assert result.trace.obstacles_world(none).shape == (0, 3)
