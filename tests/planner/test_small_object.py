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
    without = params.model_copy(update={"small_object_min_points": None})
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
