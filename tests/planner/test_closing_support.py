"""Two checks of a grasp in 3D that a projection onto the approach's XOY cannot make.

- Something to close on: ``collision.points_between_pads`` against a rod whose geometry is known,
  and every ranked grasp of seeded random scenes has the TRUE surface between its pads.
- A level closing axis: a book-like slab standing on its edge, seen from the executive's survey
  view; a closing axis tilted out of the table plane squeezes up the slab's faces and meets its top
  edge first (judged on the true mesh). With the closing-tilt cost the best grasp closes level.
  Along the camera's line of sight other slabs' closing axes leave the table plane by 6-8 degrees:
  the flat pads squeeze the faces a few degrees off their normal and rest on them at opposite ends,
  so the contact line runs 38-47 degrees off the normals (mu 0.8-1.1). Ranked after the level grasps
  (``max_level_closing_tilt_rad``), the first grasp closes level from above and needs almost none.
  The slabs are the procedural train split's (tuning data).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from zgrasp.bench.episodes import episode_seed
from zgrasp.bench.grasp_check import SOUND, TrueObject
from zgrasp.bench.offline import Evaluator, _judge
from zgrasp.services.planner.collision import closing_box, points_between_pads
from zgrasp.services.planner.multi_approach import plan_multi_approach

from . import scenes as S
from .test_random_scenes import random_scene

UP = np.array([0.0, 0.0, 1.0])
ANY_TILT = 10.0   # a max_level_closing_tilt_rad no closing axis reaches: every sound grasp counts as level


def rod(radius: float, height: float, step: float = 0.002) -> np.ndarray:
    """Surface points of a vertical cylinder on z = 0 (m)."""
    angles = np.linspace(0.0, 2 * np.pi, int(2 * np.pi * radius / step), endpoint=False)
    zs = np.arange(0.0, height, step)
    a, z = np.meshgrid(angles, zs)
    return np.column_stack([radius * np.cos(a).ravel(), radius * np.sin(a).ravel(), z.ravel()])


def top_grasp(centre_xyz) -> np.ndarray:
    """TCP pose approaching straight down, closing along y, at ``centre_xyz``: the pads' width
    along x, their length vertical."""
    T = np.eye(4)
    T[:3, :3] = np.column_stack([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])   # x, y, z axes
    T[:3, 3] = centre_xyz
    return T


def test_the_closing_box_spans_the_pads(spec):
    lo, hi = closing_box(spec, 0.06)
    assert hi - lo == pytest.approx([spec.pad_width_m, 0.06, spec.pad_length_m])
    assert lo + hi == pytest.approx(np.zeros(3))


def test_points_between_pads_of_a_rod(spec):
    neck = rod(0.012, 0.10)
    on_axis = points_between_pads(neck, top_grasp((0.0, 0.0, 0.05)), spec, 0.04)
    beside = points_between_pads(neck, top_grasp((0.029, 0.0, 0.05)), spec, 0.04)     # a chord beside the rod
    above = points_between_pads(neck, top_grasp((0.0, 0.0, 0.10 + 0.5 * spec.pad_length_m + 0.003)), spec, 0.04)
    expected = np.sum((np.abs(neck[:, 0]) <= spec.pad_width_m / 2) & (np.abs(neck[:, 2] - 0.05) <= spec.pad_length_m / 2))
    assert on_axis == expected > 0
    assert beside == 0 and above == 0


@pytest.mark.parametrize("index", range(8))
def test_every_ranked_grasp_closes_on_the_true_surface(spec, params, index):
    rng = np.random.default_rng(7000 + index)
    scene, cam = random_scene(rng)
    points, T = S.render(scene, cam, seed=index)
    result = plan_multi_approach(points, T, params)
    surface = np.concatenate([trimesh.sample.sample_surface(o, 20000, seed=index)[0] for o in scene.objects])
    for g in result.ranked_grasps:
        assert points_between_pads(surface, g.T_world_tcp, spec, g.opening_m) > 0, g.approach


@pytest.fixture(scope="module")
def evaluator() -> Evaluator:
    return Evaluator()


def test_a_slab_on_its_edge_is_closed_level(evaluator):
    name = "proc-train-0723"       # train split: a 153 x 14 x 109 mm slab standing on its long edge
    seed = episode_seed(0, name, 0)
    spec, T_object, world = evaluator.place(name, seed)
    points, T = evaluator.cloud([*evaluator.table_meshes(), world], evaluator.survey_pose(), seed, 0)
    truth = TrueObject.from_mesh(spec.visual_mesh(), T_object, 5000, seed=1)
    plan = evaluator.planners["multi_approach"]
    # with 16-voxel normals (the default), or with the two 3-voxel pieces over the slab's footprint
    # merged into it (stacked_cluster_min_share, the default), the level grasp also ranks first
    # without the preference
    no_preference = {"score_closing_tilt_cost": 0.0, "max_level_closing_tilt_rad": ANY_TILT, "normal_neighbours": 8,
                     "stacked_cluster_min_share": None}
    untilted = plan(points, T, evaluator.planner_params.model_copy(update=no_preference), 0, 0)
    tilted = untilted.ranked_grasps[0].T_world_tcp[:3, 1] @ UP
    assert abs(tilted) > np.sin(np.radians(5.0))
    assert not _judge(evaluator, untilted.ranked_grasps[0], truth).sound
    best = plan(points, T, evaluator.planner_params, 0, 0).ranked_grasps[0]
    assert abs(best.T_world_tcp[:3, 1] @ UP) < np.sin(np.radians(2.0))
    verdict = _judge(evaluator, best, truth)
    assert verdict.sound, verdict.detail
    assert best.score_parts["closing_tilt"] >= 0.0


SLABS = ("proc-train-0733", "proc-train-0847", "proc-train-0871")


def first_view(ev: Evaluator, name: str):
    seed = episode_seed(0, name, 0)
    spec, T_object, world = ev.place(name, seed)
    points, T = ev.cloud([*ev.table_meshes(), world], ev.survey_pose(), seed, 0)
    return points, T, TrueObject.from_mesh(spec.visual_mesh(), T_object, 5000, seed=1)


def closing_tilt_rad(grasp) -> float:
    return float(np.arcsin(min(1.0, abs(grasp.T_world_tcp[2, 1]))))


def plan_with(ev: Evaluator, points, T, **update):
    return ev.planners["multi_approach"](points, T, ev.planner_params.model_copy(update=update), 0, 0)


@pytest.mark.parametrize("name", SLABS)
def test_a_standing_slab_is_grasped_level_and_soundly(evaluator, name):
    points, T, truth = first_view(evaluator, name)
    limit = evaluator.planner_params.max_level_closing_tilt_rad
    # 16-voxel normals, or the pads' patch on the modelled surface (which came later): level anyway
    before = plan_with(evaluator, points, T, max_level_closing_tilt_rad=ANY_TILT, normal_neighbours=8,
                       friction_patch_weight=0.0)
    assert before.kind == "grasp" and closing_tilt_rad(before.ranked_grasps[0]) > limit
    assert _judge(evaluator, before.ranked_grasps[0], truth).mu_needed > 0.6

    after = plan_with(evaluator, points, T)
    assert after.kind == "grasp"
    best = after.ranked_grasps[0]
    assert closing_tilt_rad(best) <= limit
    verdict = _judge(evaluator, best, truth)
    assert verdict.verdict == SOUND and verdict.mu_needed < 0.2
    tilts = [closing_tilt_rad(g) > limit for g in after.ranked_grasps]
    assert tilts == sorted(tilts)          # every level grasp before every tilted one


def test_tilted_grasps_fill_the_ranking_when_too_few_level_ones_are_found(evaluator):
    points, T, _ = first_view(evaluator, SLABS[0])
    result = plan_with(evaluator, points, T, max_level_closing_tilt_rad=0.0)   # only an exactly level axis is level
    assert result.kind == "grasp" and len(result.ranked_grasps) == evaluator.planner_params.top_k
    tilted = [closing_tilt_rad(g) > 0.0 for g in result.ranked_grasps]
    assert any(tilted) and tilted == sorted(tilted)
    assert any(c.outcome.startswith("tilted:") for c in result.trace.candidates)
