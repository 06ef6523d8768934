"""A small object seen from afar (``acquire.with_small_object_picked``): a box 12-18 mm across
seen from 0.85 m fills fewer voxels of 3 mm than step A's ``cluster_min_points`` (30), so step A
finds no object and the episode ends there. When no cluster reaches that, the default planner
takes the central cluster of at least ``small_object_min_points`` voxels: the box, whose plan
then gives a grasp or asks for a nearer view."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.bench.raycast import render_sim_like
from zgrasp.services.sim.params import load_sim_params

from . import scenes as S
from . import shapes as P

BOXES = [(0.014, 0.012, 0.016), (0.012, 0.012, 0.012), (0.018, 0.014, 0.012)]


def test_a_small_box_seen_from_afar_is_found(params, spec):
    if P.PLANNER != "multi_approach":
        pytest.skip("the small-object fallback is the default planner's")
    sim = load_sim_params()
    without = params.model_copy(update={"small_object_min_points": None, "closer_view_distance_m": 0.0})
    lost_at_a, answered, sound = 0, 0, 0
    for size in BOXES:
        scene = S.Scene([S.on_table(S.box(size), P.TH, yaw_rad=0.3)], P.TH)
        for elevation in (35, 55, 75):
            points, T = render_sim_like(scene.meshes(), S.orbit_pose((0, 0, P.TH + 0.006), 0.85, elevation, 10),
                                        sim, seed=3)
            before = P.plan(points, T, without)
            if before.kind != "no_grasp" or not before.reason.startswith("A:"):
                continue
            lost_at_a += 1
            result = P.plan(points, T, params)
            answered += result.kind != "no_grasp"
            if result.kind == "grasp":
                g = result.grasp
                centre = g.T_world_tcp[:3, :3].T @ (np.array([0.0, 0.0, P.TH + 0.006]) - g.T_world_tcp[:3, 3])
                reach = np.array([spec.pad_width_m, g.opening_m, spec.pad_length_m]) / 2 + [0.0, 0.0, 0.006]
                assert (np.abs(centre) <= reach).all(), f"the box's centre {centre} (TCP frame) is not between the pads"
                sound += not P.grasp_problems(result.grasp, scene, spec, result, points)
    assert lost_at_a >= 5, f"{lost_at_a} of 9 views lost at step A without the fallback"
    assert answered >= 3 and sound >= 1, (lost_at_a, answered, sound)


LOW_BOXES = [(0.022, 0.020, 0.013), (0.018, 0.015, 0.013), (0.024, 0.025, 0.016)]   # lower than 16 mm


def test_a_box_lower_than_the_tables_noise_band_is_looked_at_again_from_closer(params, spec):
    """From 0.95 m the table's noise band (3 sigma of the depth noise) is 16 mm deep, and a box 13 mm
    tall does not stand out of it: step A finds the table and nothing on it. The plan then asks for
    the same view moved in along its optical axis to ``closer_view_distance_m`` from the table, from
    where the box is found and grasped; with the rule off, or on the last view, no grasp."""
    if P.PLANNER != "multi_approach":
        pytest.skip("the closer view is the default planner's")
    sim = load_sim_params()
    off = params.model_copy(update={"closer_view_distance_m": 0.0})
    lost, closer, grasped = 0, 0, 0
    for size in LOW_BOXES:
        scene = S.Scene([S.on_table(S.box(size), P.TH, yaw_rad=0.4)], P.TH)
        for elevation in (55, 75):
            points, T = render_sim_like(scene.meshes(), S.orbit_pose((0, 0, P.TH), 0.95, elevation, 20), sim, seed=5)
            before = P.plan(points, T, off)
            if before.kind != "no_grasp" or not before.reason.startswith("A:"):
                continue
            lost += 1
            last = P.plan(points, T, params.model_copy(update={"max_views": 1}))
            assert last.kind == "no_grasp" and last.reason.startswith("A:"), last.reason
            result = P.plan(points, T, params)
            assert result.kind == "next_view" and result.next_view.rule == "closer", result.reason
            T_near = result.next_view.T_world_sensor
            along = T_near[:3, 2]
            assert np.allclose(T_near[:3, :3], T[:3, :3]) and np.allclose(np.cross(T_near[:3, 3] - T[:3, 3], along), 0,
                                                                         atol=1e-9)
            to_table = (P.TH - T_near[2, 3]) / along[2]
            assert to_table == pytest.approx(params.closer_view_distance_m, abs=0.002)   # to the table the plan found
            closer += 1
            near_points, T2 = render_sim_like(scene.meshes(), T_near, sim, seed=6)
            again = P.plan(near_points, T2, params, view_index=1)
            if again.kind == "grasp" and not P.grasp_problems(again.grasp, scene, spec, again, near_points):
                grasped += 1
    assert lost >= 4, f"only {lost} of 6 views lost the box at step A"
    assert closer == lost and grasped >= lost - 1, (lost, closer, grasped)
