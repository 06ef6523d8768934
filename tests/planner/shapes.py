"""Scenes of issue 8 for the multi-approach planner, and the true-mesh soundness oracle.

The oracle is independent of the planner: the tests' own hand model (``conftest``), the true
mesh's occupancy (``scenes.occupancy``) and the evaluator's force-closure check on the true mesh
(``zgrasp.bench.force_closure``: contacts found by closing the pads onto the mesh).
"""

from __future__ import annotations

import os

import numpy as np
import trimesh

from zgrasp.bench.force_closure import required_friction
from zgrasp.services.planner.registry import PLANNERS

from . import scenes as S
from .conftest import TABLE_HEIGHT as TH
from .conftest import hand_sample_points, observed_points_in_hand

# ZGRASP_TEST_PLANNER=force_balance runs these tests on the paper's planner (they fail there).
PLANNER = os.environ.get("ZGRASP_TEST_PLANNER", "multi_approach")
MU_SOUND = 0.4                 # the evaluator's friction limit for a sound grasp
FINGER_TABLE_MARGIN_M = 0.002  # the arm refuses fingertips lower than this above the table


def plan(points, T, params, view_index=0, alternative=0):
    """The planner under test."""
    return PLANNERS[PLANNER](points, T, params, view_index, alternative)


def short_can_scene():
    """A short can (r 33 mm, h 60 mm) seen at 45 degrees elevation."""
    scene = S.Scene([S.on_table(S.cylinder(0.033, 0.06), TH)], TH)
    return scene, S.orbit_pose((0, 0, TH + 0.03), 0.5, 45, 0)


def wide_box_scene():
    """A wide box 200 x 60 x 100 mm lying, seen broadside (along its long side) at 30 degrees."""
    scene = S.Scene([S.on_table(S.box((0.20, 0.06, 0.10)), TH)], TH)
    return scene, S.orbit_pose((0, 0, TH + 0.05), 0.5, 30, 0)


def ball_scene(radius=0.035):
    """A ball on the table (held still by nothing but the test) seen at 45 degrees."""
    scene = S.Scene([S.on_table(trimesh.creation.icosphere(4, radius), TH)], TH)
    return scene, S.orbit_pose((0, 0, TH + radius), 0.5, 45, 20)


def bottle_scene():
    scene = S.Scene([S.on_table(S.beer_bottle(), TH, yaw_rad=0.4)], TH)
    return scene, S.orbit_pose((0, 0, TH + 0.11), 0.55, 35, 10)


def grasp_problems(grasp, scene: S.Scene, spec, result, points) -> list[str]:
    """Why ``grasp`` is not sound on the true scene (empty: sound): the open hand and its approach
    inside the true mesh, fingertips below the arm's table margin, observed points in the hand,
    or more friction than ``MU_SOUND`` needed at the true contacts."""
    problems = []
    hand = hand_sample_points(grasp.T_world_tcp, grasp.opening_m, spec)
    lowest = hand[:, 2].min() - scene.table_height_m
    if lowest < FINGER_TABLE_MARGIN_M:
        problems.append(f"hand {lowest * 1000:.1f} mm above the table")
    inside = int(S.occupancy(scene.objects, hand).sum())
    if inside:
        problems.append(f"{inside} hand samples inside the true mesh")
    single = type(result)(result.kind, result.reason, grasp, None, result.timing_ms, result.trace)
    hits = observed_points_in_hand(single, points, spec, scene)
    if hits:
        problems.append(f"{hits} observed points in the hand")
    mesh = trimesh.util.concatenate(scene.objects)
    closure = required_friction(np.asarray(mesh.vertices), np.asarray(mesh.faces), grasp.T_world_tcp,
                                grasp.opening_m, spec)
    if not closure.mu_needed <= MU_SOUND:
        problems.append(f"friction {closure.mu_needed:.2f} needed ({closure.reason})")
    return problems


def assert_the_hand_no_longer_enters(scene: S.Scene, spec, points, T, params, before_params) -> None:
    """Under ``before_params`` the plan's grasp puts the open hand into the true mesh; under
    ``params`` its grasp is sound (:func:`grasp_problems`)."""
    before = plan(points, T, before_params)
    assert before.kind == "grasp", before.reason
    assert any("inside the true mesh" in why for why in grasp_problems(before.grasp, scene, spec, before, points))
    result = plan(points, T, params)
    assert result.kind == "grasp", result.reason
    problems = grasp_problems(result.grasp, scene, spec, result, points)
    assert not problems, problems


def ranked_in_order(approaches: list[str], scores: list[float]) -> bool:
    """The ranked list's order: by score, highest first, whichever approach found each grasp."""
    return len(approaches) == len(scores) and list(scores) == sorted(scores, reverse=True)
