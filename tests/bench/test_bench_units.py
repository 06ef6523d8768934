"""The bench's pure parts: episode seeds, the manifest and result store, the failure taxonomy, the baselines."""

from __future__ import annotations

import json

import numpy as np
import pytest

from common.messages import EpisodeResult
from services.planner.baselines import BASELINES, min_width_direction
from services.planner.params import PlannerParams
from services.planner.service import PLANNERS
from tests.planner import scenes as S
from zgrasp.bench.episodes import (
    PAPER_OBJECTS, BenchDir, Manifest, episode_seed, make_episodes, resolve_objects,
)
from zgrasp.bench.metrics import aggregate, failure_category, wilson_interval

LIBRARY = ["beer_bottle", "box", "ikea_cup", "mayo_jar", "oatmeal_box", "spray_bottle", "water_bottle"]


def test_seeds_are_the_same_for_every_planner_and_stable_in_the_pose_count():
    eps = make_episodes(["force_balance", "centroid"], ["box", "ikea_cup"], 5, bench_seed=3)
    assert len(eps) == 20 and len({e.key for e in eps}) == 20
    fb = {(e.object, e.pose_index): e.seed for e in eps if e.planner == "force_balance"}
    cb = {(e.object, e.pose_index): e.seed for e in eps if e.planner == "centroid"}
    assert fb == cb
    fewer = make_episodes(["force_balance"], ["box", "ikea_cup"], 2, bench_seed=3)
    assert all(fb[(e.object, e.pose_index)] == e.seed for e in fewer)
    assert episode_seed(3, "box", 0) != episode_seed(4, "box", 0) != episode_seed(3, "ikea_cup", 0)
    assert episode_seed(3, "box", 0) == episode_seed(3, "box", 0)


def test_objects_resolve():
    assert resolve_objects("paper", LIBRARY) == list(PAPER_OBJECTS)
    assert resolve_objects("all", LIBRARY) == LIBRARY
    assert resolve_objects("box,box,ikea_cup", LIBRARY) == ["box", "ikea_cup"]
    with pytest.raises(ValueError, match="unknown object"):
        resolve_objects("box,teapot", LIBRARY)


def _result(ep, success=True, phase="", reason="", **kw) -> EpisodeResult:
    return EpisodeResult(episode_id=ep.episode_id, object=ep.object, seed=ep.seed, planner=ep.planner,
                         success=success, failure_phase=phase, failure_reason=reason, **kw)


def test_results_are_keyed_once_and_partial_episodes_are_cleared(tmp_path):
    bench = BenchDir(tmp_path, "t")
    eps = make_episodes(["force_balance"], ["box", "ikea_cup"], 2, 0)
    manifest = Manifest("t", ["force_balance"], ["box", "ikea_cup"], 2, 0, 2, eps)
    bench.write_manifest(manifest)
    assert bench.read_manifest().same_episodes(manifest)
    bench.write_result(eps[0], _result(eps[0]))
    partial = bench.episode_dir(eps[1]) / "parts"
    partial.mkdir(parents=True)
    (partial / "sim.rrd").write_bytes(b"x")
    assert [e.key for e in bench.pending(manifest)] == [e.key for e in eps[1:]]
    assert bench.clear_partial(eps[1]) and not bench.episode_dir(eps[1]).exists()
    assert not bench.clear_partial(eps[0]) and bench.read_result(eps[0]) is not None
    (bench.result_path(eps[0])).write_text("{broken")          # a torn file counts as not done
    assert len(bench.pending(manifest)) == 4


@pytest.mark.parametrize("phase, reason, category", [
    ("plan", "E: no graspable zone (narrowest scan line 90.0 mm > 81.0 mm) (view 2 of 2)",
     "no zone: object wider than the hand's range (E)"),
    ("plan", "F: graspable zone narrower than the hand width 22 mm (view 2 of 2)", "zone narrower than the hand (F)"),
    ("plan", "G: XOZ force balance failed on all 3 rectangles tried", "XOZ balance rejected (G)"),
    ("plan", "collision: no collision-free grasp among 4 rectangles", "no collision-free grasp"),
    ("plan", "H: no main plane in the object cloud (after E: ...)", "no next view (H)"),
    ("plan", "centroid: the cloud reaches 52.0 mm from its centroid", "no zone: object wider than the hand's range (E)"),
    ("pregrasp", "unreachable: tcp target: no IK solution; ik_failure: ...", "IK failure / unreachable"),
    ("pregrasp", "collision: path blocked; collision: path blocked", "arm collision on the way to pre-grasp"),
    ("approach", "collision: forearm hits the table", "collision on approach"),
    ("approach", "pregrasp unreachable: no IK solution; approach collision: wrist hits the table",
     "collision on approach"),
    ("pregrasp", "pregrasp ik_failure: no solution; pregrasp unreachable: outside", "IK failure / unreachable"),
    ("approach", "approach execution_failed: arrived 9 mm from the target; pregrasp collision: forearm",
     "collision on approach"),
    ("verdict", "gripper closed on nothing (width 1.0 mm)", "closed on nothing"),
    ("verdict", "object not lifted: 0.010 m above its rest pose, needs > 0.100 m", "slipped during lift"),
    ("verdict", "object moved in the hand during the hold: slip 9.0 mm", "slipped during hold"),
    ("verdict", "object fell off the table (z = -0.100 m)", "knocked off the table"),
    ("plan", "no_reply: nobody answered", "service error"),
    ("next_view", "unreachable: sensor target: no IK solution", "next view unreachable / refused"),
    ("next_view", "execution_failed: protective stop", "next view unreachable / refused"),
    ("service", "service error after 2 attempt(s): no_reply", "service error"),
])
def test_failure_taxonomy(phase, reason, category):
    ep = make_episodes(["force_balance"], ["box"], 1, 0)[0]
    assert failure_category(_result(ep, False, phase, reason)) == category


def test_pushed_object_is_its_own_category():
    ep = make_episodes(["force_balance"], ["box"], 1, 0)[0]
    T0, T1 = np.eye(4), np.eye(4)
    T1[0, 3] = 0.05
    r = _result(ep, False, "verdict", "object not lifted", ground_truth={"reset": {"T_world_object": T0.tolist()},
                                                                          "close": {"T_world_object": T1.tolist()}})
    assert failure_category(r) == "pushed away before the close"


def test_aggregates_count_each_result_once():
    eps = make_episodes(["force_balance", "centroid"], ["box"], 3, 0)
    results = [_result(e, success=e.planner == "force_balance" or e.pose_index == 0, views_used=1 + (e.pose_index == 2),
                       phase="" if e.planner == "force_balance" else "plan", reason="" if e.planner == "force_balance"
                       else "centroid: the cloud reaches", wall_time_s=2.0) for e in eps]
    by_planner, by_object = aggregate(results)
    fb, cb = by_planner["force_balance"], by_planner["centroid"]
    assert (fb.n, fb.success, cb.n, cb.success) == (3, 3, 3, 1)
    assert fb.success_within_two_views == 3 and fb.views == {1: 2, 2: 1}
    assert by_object[("centroid", "box")].categories["success"] == 1
    lo, hi = wilson_interval(3, 3)
    assert 0.4 < lo < 0.6 and hi == 1.0
    json.dumps(fb.summary())


def test_min_width_of_a_rectangle_is_its_short_side():
    rng = np.random.default_rng(0)
    pts = rng.uniform([-0.05, -0.02], [0.05, 0.02], (500, 2))
    a = 0.4
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    width, normal = min_width_direction(pts @ R.T)
    assert width == pytest.approx(0.04, abs=0.002)
    assert abs(normal @ (R @ [0.0, 1.0])) == pytest.approx(1.0, abs=1e-3)


@pytest.fixture(scope="module")
def cylinder_cloud():
    table = 0.75
    scene = S.Scene([S.on_table(S.cylinder(0.03, 0.12), table, yaw_rad=0.3)], table)
    return S.render(scene, S.orbit_pose((0, 0, table + 0.06), 0.5, 40, 10), seed=0)


def test_baselines_are_served_by_the_planner_and_grasp_a_cylinder(cylinder_cloud):
    points, T = cylinder_cloud
    assert set(PLANNERS) == {"force_balance", *BASELINES} and set(BASELINES) == {"centroid", "min_width"}
    params = PlannerParams()
    r = BASELINES["min_width"](points, T, params, 0)
    assert r.kind == "grasp", r.reason
    g = r.grasp
    assert g.width_m == pytest.approx(0.06, abs=0.01)
    # the cylinder's axis (x = y = 0) passes between the pads, within their width and length
    o, R = g.T_world_tcp[:3, 3], g.T_world_tcp[:3, :3]
    local = R.T @ (np.array([0.0, 0.0, o[2]]) - o)
    assert abs(local[0]) < params.gripper.pad_width_m / 2 and abs(local[2]) < params.gripper.pad_length_m / 2
    c = BASELINES["centroid"](points, T, params, 0)
    assert c.kind in ("grasp", "no_grasp") and c.reason
    if c.kind == "grasp":
        assert c.grasp.T_world_tcp[2, 2] == pytest.approx(-1.0, abs=1e-6)   # top-down approach
    for result in (r, c):
        assert result.timing_ms["total"] > 0 and "acquire" in result.timing_ms
