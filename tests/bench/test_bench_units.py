"""The bench's pure parts: episode seeds, the manifest and result store, the failure taxonomy, the baselines."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.planner import scenes as S
from zgrasp.bench import metrics as M
from zgrasp.bench.cameras import RandomSurveyParams, arm_reaches_sensor_pose, random_survey_pose, survey_poses
from zgrasp.bench.episodes import (
    PAPER_OBJECTS,
    BenchDir,
    Manifest,
    episode_seed,
    make_episodes,
    resolve_objects,
)
from zgrasp.bench.metrics import aggregate, failure_category, wilson_interval
from zgrasp.common.messages import EpisodeResult
from zgrasp.services.planner.baselines import BASELINES, min_width_direction
from zgrasp.services.planner.params import PlannerParams
from zgrasp.services.planner.registry import DEFAULT_PLANNER, PAPER_PLANNER
from zgrasp.services.planner.service import PLANNERS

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


def test_a_bench_with_random_survey_views_is_another_bench(tmp_path):
    """The first view is part of what a bench's episodes are: resumed only with the same cameras."""
    bench = BenchDir(tmp_path, "t")
    eps = make_episodes(["multi_approach"], ["box"], 2, 0)
    manifest = Manifest("t", ["multi_approach"], ["box"], 2, 0, 2, eps, cameras="random")
    bench.write_manifest(manifest)
    again = bench.read_manifest()
    assert again.cameras == "random" and again.same_episodes(manifest)
    assert not again.same_episodes(Manifest("t", ["multi_approach"], ["box"], 2, 0, 2, eps))


def test_random_survey_views_look_at_the_survey_target_from_the_ranges_drawn():
    ranges = RandomSurveyParams()
    eye, target = np.array([0.22, 0.0, 0.58]), np.array([0.5, 0.0, 0.0])
    seeds = [episode_seed(0, f"proc-train-{i:04d}", 0) for i in range(200)]
    turns = []
    for seed in seeds:
        T = random_survey_pose(ranges, eye, target, seed)
        offset = T[:3, 3] - target
        distance = np.linalg.norm(offset)
        np.testing.assert_allclose(T[:3, 2], -offset / distance, atol=1e-9)         # optical z at the target
        assert ranges.distance_m[0] <= distance <= ranges.distance_m[1]
        assert ranges.elevation_deg[0] <= np.degrees(np.arcsin(offset[2] / distance)) <= ranges.elevation_deg[1]
        turns.append(np.degrees(np.arctan2(offset[1], offset[0]) - np.arctan2(eye[1] - target[1], eye[0] - target[0])))
    turns = (np.array(turns) + 180.0) % 360.0 - 180.0
    assert ranges.azimuth_offset_deg[0] <= turns.min() < -45 and 45 < turns.max() <= ranges.azimuth_offset_deg[1]
    np.testing.assert_array_equal(random_survey_pose(ranges, eye, target, seeds[0]),
                                  random_survey_pose(ranges, eye, target, seeds[0]))
    left = [random_survey_pose(ranges, eye, target, seed, lambda T: T[1, 3] > 0.1)[1, 3] for seed in seeds[:20]]
    assert min(left) > 0.1                                            # redrawn until the predicate holds
    assert set(survey_poses("survey", seeds[:3]).values()) == {None}
    assert len({str(T) for T in survey_poses("random", seeds[:3]).values()}) == 3


def test_the_arm_reaches_the_survey_view_and_not_a_pose_beyond_its_workspace():
    from zgrasp.common.geometry import look_at

    reachable = arm_reaches_sensor_pose()
    target = np.array([0.5, 0.0, 0.0])
    assert reachable(look_at(np.array([0.22, 0.0, 0.58]), target, np.array([0.0, 0.0, 1.0])))
    assert not reachable(look_at(np.array([1.5, 0.0, 0.5]), target, np.array([0.0, 0.0, 1.0])))
    assert not reachable(look_at(np.array([0.5, 0.0, 0.005]), np.array([0.6, 0.0, 0.005]), np.array([0.0, 0.0, 1.0])))


TH = 0.75


def _planner_reasons() -> dict[str, str]:
    """The reasons the planner itself gives when each step fails (real plans on ray-cast scenes)."""
    from zgrasp.services.planner.pipeline import plan

    wide = S.Scene([S.on_table(S.box((0.20, 0.15, 0.10)), TH)], TH)       # wider than the range everywhere
    can = S.Scene([S.on_table(S.cylinder(0.03, 0.12), TH)], TH)
    empty = S.Scene([], TH)
    cam = S.orbit_pose((0, 0, TH + 0.05), 0.5, 30, 0)
    wide_cloud, can_cloud, empty_cloud = (S.render(scene, cam, seed=0) for scene in (wide, can, empty))
    p = PlannerParams()
    last = p.max_views - 1
    reasons = {
        "A": plan(*empty_cloud, p, view_index=last),
        "E": plan(*can_cloud, PlannerParams(min_finger_clearance_m=p.max_opening_m), view_index=last),  # no line fits
        "F": plan(*can_cloud, PlannerParams(hand_width_m=0.2), view_index=last),
        "G": plan(*can_cloud, PlannerParams(xoz_diff_max_m=1e-9), view_index=last),
        "collision": plan(*can_cloud, PlannerParams(table_clearance_m=0.3), view_index=last),
        "H": plan(*wide_cloud, p, view_index=0, alternative=8),
        "centroid": BASELINES["centroid"](*wide_cloud, p, last),
        "min_width": BASELINES["min_width"](*wide_cloud, p, last),
    }
    for step, result in reasons.items():
        assert result.kind == "no_grasp", (step, result.kind, result.reason)
    return {step: result.reason for step, result in reasons.items()}


def _verdict_reasons() -> dict[str, str]:
    """The sim's verdict reasons for each way a lifted grasp fails (services/sim/verdict.py)."""
    from zgrasp.common.gripper import load_gripper_spec
    from zgrasp.services.sim.params import SimParams
    from zgrasp.services.sim.verdict import HoldRecord, judge

    p, spec = SimParams(), load_gripper_spec()
    pad = np.array([[0.0, 0.0, 0.0]])
    held = dict(rest_z_m=0.0, z_m=0.15, slip_m=0.0, rotation_rad=0.0, width_m=0.05, contacts_left=pad, contacts_right=pad)
    cases = {
        "fell off": dict(held, z_m=p.off_table_height_m - 0.1),
        "closed on nothing": dict(held, width_m=0.0),
        "not lifted": dict(held, z_m=0.01),
        "not between": dict(held, contacts_right=np.zeros((0, 3))),
        "moved in the hand": dict(held, slip_m=10 * p.verdict_max_slip_m),
    }
    verdicts = {name: judge(HoldRecord(**rec), p, spec, min_lift_m=0.10) for name, rec in cases.items()}
    assert not any(v.held for v in verdicts.values())
    return {name: v.reason for name, v in verdicts.items()}


@pytest.fixture(scope="module")
def reasons() -> dict[str, str]:
    return {**_planner_reasons(), **_verdict_reasons()}


# (phase, reason: a key of the real reasons above, or the executive's/arm's documented format, category)
@pytest.mark.parametrize("phase, reason, category", [
    ("plan", "A", M.NO_OBJECT),
    ("plan", "E", M.TOO_WIDE),
    ("plan", "F", M.ZONE_TOO_NARROW),
    ("plan", "G", M.XOZ_REJECTED),
    ("plan", "collision", M.NO_COLLISION_FREE_GRASP),
    ("plan", "H", M.NO_NEXT_VIEW),
    ("plan", "centroid", M.TOO_WIDE),
    ("plan", "min_width", M.TOO_WIDE),
    ("verdict", "closed on nothing", M.CLOSED_ON_NOTHING),
    ("verdict", "not lifted", M.SLIPPED_LIFT),
    ("verdict", "not between", M.SLIPPED_LIFT),
    ("verdict", "moved in the hand", M.SLIPPED_HOLD),
    ("verdict", "fell off", M.KNOCKED_OFF),
    # the executive joins the twins' refusals as "<stage> <MoveResult code>: <reason>; ..."
    ("pregrasp", "unreachable: tcp target: no IK solution; ik_failure: ...", M.IK_FAILURE),
    ("pregrasp", "collision: path blocked; collision: path blocked", M.PREGRASP_COLLISION),
    ("approach", "collision: forearm hits the table", M.APPROACH_COLLISION),
    ("approach", "pregrasp unreachable: no IK solution; approach collision: wrist hits the table", M.APPROACH_COLLISION),
    ("pregrasp", "pregrasp ik_failure: no solution; pregrasp unreachable: outside", M.IK_FAILURE),
    ("approach", "approach execution_failed: arrived 9 mm from the target; pregrasp collision: forearm",
     M.APPROACH_COLLISION),
    ("plan", "no_reply: nobody answered", M.SERVICE_ERROR),
    ("next_view", "unreachable: sensor target: no IK solution", M.NEXT_VIEW_REFUSED),
    ("next_view", "execution_failed: protective stop", M.NEXT_VIEW_REFUSED),
    ("service", "service error after 2 attempt(s): no_reply", M.SERVICE_ERROR),
    ("reset", "unknown_object: no object 'teapot'", M.SETUP_FAILURE),
])
def test_failure_taxonomy(reasons, phase, reason, category):
    ep = make_episodes(["force_balance"], ["box"], 1, 0)[0]
    assert category in M.CATEGORIES
    text = reasons.get(reason, reason)
    assert failure_category(_result(ep, False, phase, text)) == category, text


def test_pushed_object_is_its_own_category():
    ep = make_episodes(["force_balance"], ["box"], 1, 0)[0]
    T0, T1 = np.eye(4), np.eye(4)
    T1[0, 3] = 0.05
    r = _result(ep, False, "verdict", "object not lifted", ground_truth={"reset": {"T_world_object": T0.tolist()},
                                                                          "close": {"T_world_object": T1.tolist()}})
    assert failure_category(r) == M.PUSHED_AWAY
    knocked = _result(ep, False, "verdict", "gripper closed on nothing (width 0.0 mm)", ground_truth=r.ground_truth)
    assert failure_category(knocked) == M.PUSHED_AWAY        # closed on nothing because the object was gone
    T1[0, 3] = 0.01
    stayed = _result(ep, False, "verdict", "gripper closed on nothing (width 0.0 mm)",
                     ground_truth={"reset": {"T_world_object": T0.tolist()}, "close": {"T_world_object": T1.tolist()}})
    assert failure_category(stayed) == M.CLOSED_ON_NOTHING


def test_aggregates_count_each_result_once():
    eps = make_episodes(["force_balance", "centroid"], ["box"], 3, 0)
    results = [_result(e, success=e.planner == "force_balance" or e.pose_index == 0, views_used=1 + (e.pose_index == 2),
                       phase="" if e.planner == "force_balance" else "plan", reason="" if e.planner == "force_balance"
                       else "centroid: the cloud reaches", wall_time_s=2.0) for e in eps]
    by_planner, by_object = aggregate(results)
    fb, cb = by_planner["force_balance"], by_planner["centroid"]
    assert (fb.n, fb.success, cb.n, cb.success) == (3, 3, 3, 1)
    assert fb.success_within_two_views == 3 and fb.views == {1: 2, 2: 1}
    assert by_object[("centroid", "box")].categories[M.SUCCESS] == 1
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
    assert set(PLANNERS) == {DEFAULT_PLANNER, PAPER_PLANNER, *BASELINES} and set(BASELINES) == {"centroid", "min_width"}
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
