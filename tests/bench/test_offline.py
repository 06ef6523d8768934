"""The planner-only evaluator: its judge on hand-made grasps with known answers, repeatable runs, and
its seeded random cameras."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh

from zgrasp.bench.cameras import RandomCameraParams, delivered, random_camera
from zgrasp.bench.force_closure import PAD_GRID
from zgrasp.bench.grasp_check import VERDICTS, TrueObject, score_grasp
from zgrasp.bench.offline import Evaluator, run, summarize
from zgrasp.common.gripper import load_gripper_spec
from zgrasp.services.planner.registry import DEFAULT_PLANNER

REPO = Path(__file__).resolve().parents[2]
SPEC = load_gripper_spec()
APPROACH_M = 0.10
MU_MAX = 0.4


def top_down(x: float, y: float, z: float, closing_yaw_rad: float = 0.0) -> np.ndarray:
    """TCP pose approaching straight down (TCP z = world -z), closing along world (cos yaw, sin yaw, 0)."""
    c, s = np.cos(closing_yaw_rad), np.sin(closing_yaw_rad)
    yaxis, zaxis = np.array([c, s, 0.0]), np.array([0.0, 0.0, -1.0])
    T = np.eye(4)
    T[:3, :3] = np.column_stack([np.cross(yaxis, zaxis), yaxis, zaxis])
    T[:3, 3] = (x, y, z)
    return T


def standing(mesh: trimesh.Trimesh) -> TrueObject:
    mesh = mesh.copy()
    mesh.apply_translation([0.0, 0.0, -mesh.bounds[0, 2]])
    return TrueObject.from_mesh(mesh, np.eye(4), samples=20000)


def judge(obj: TrueObject, T: np.ndarray, opening_m: float = 0.08, pad_rays: int = PAD_GRID):
    return score_grasp(T, opening_m, obj, 0.0, SPEC, APPROACH_M, MU_MAX, pad_rays=pad_rays)


@pytest.fixture(scope="module")
def can():
    return standing(trimesh.creation.cylinder(radius=0.03, height=0.12, sections=96))


def test_a_top_down_grasp_across_a_can_is_sound(can):
    score = judge(can, top_down(0.0, 0.0, 0.10))
    assert score.verdict == "sound" and score.mu_needed < 0.05


def test_fingers_below_the_table_top_are_unsound():
    puck = standing(trimesh.creation.box((0.05, 0.05, 0.03)))
    score = judge(puck, top_down(0.0, 0.0, 0.012))        # pad tips 20 mm below the TCP: 8 mm under the table
    assert score.verdict == "hand below the table top" and score.detail.startswith("8.0 mm")


def test_a_finger_inside_the_object_is_unsound(can):
    assert judge(can, top_down(0.03, 0.0, 0.10), opening_m=0.07).verdict == "hand hits the object at the grasp"


def _box(size, centre) -> trimesh.Trimesh:
    box = trimesh.creation.box(size)
    box.apply_translation(centre)
    return box


def test_a_hand_that_must_pass_through_an_overhang_is_unsound():
    # a block to grasp, a post beside the hand and a beam over it, 80 mm above the palm at the grasp
    block = _box((0.03, 0.03, 0.04), (0, 0, 0.02))
    post = _box((0.02, 0.02, 0.18), (0, 0.08, 0.09))
    beam = _box((0.12, 0.15, 0.01), (0, 0.015, 0.175))
    gantry = standing(trimesh.util.concatenate([block, post, beam]))
    assert judge(gantry, top_down(0.0, 0.0, 0.03)).verdict == "hand hits the object on the approach"
    without_beam = standing(trimesh.util.concatenate([block, post]))
    assert judge(without_beam, top_down(0.0, 0.0, 0.03)).verdict == "sound"


def test_pads_on_a_steep_cone_need_the_slope_as_friction():
    # frustum r 0.04 -> 0.01 over 0.05 m: the pads touch its flank, tilted atan(0.03 / 0.05) from vertical
    cone = standing(trimesh.creation.revolve(np.array([(0, 0), (0.04, 0), (0.01, 0.05), (0, 0.05)]), sections=128))
    score = judge(cone, top_down(0.0, 0.0, 0.045), opening_m=0.085)
    assert score.verdict == "needs more friction"
    assert score.mu_needed == pytest.approx(0.03 / 0.05, abs=0.05)


def test_a_pad_on_a_sharp_edge_needs_the_judges_finer_rays():
    """A triangular prism held by a face and the opposite edge: a flat pad on the edge pushes along
    its own normal, inside the edge's cone of normals, so the grasp is sound (and the 2 mm contact
    band, symmetric about the edge, says so once it is sampled finely). The default 9 rays across
    the 22 mm pad are 2.75 mm apart, wider than the band's reach on faces 60 deg off the pad: the
    patch is then one ray on one face, and the verdict turns on where the edge falls between rays.
    With ``pad_rays`` = 65 it does not."""
    r = 0.05 / np.sqrt(3)                                      # circumradius of a 50 mm triangle, m
    prism = standing(trimesh.creation.cylinder(radius=r, height=0.08, sections=3))   # an edge at +x
    verdicts = {rays: [judge(prism, top_down(r / 4, offset_m, 0.06), pad_rays=rays).sound
                       for offset_m in (0.0, 0.0003, 0.001, 0.002)] for rays in (9, 65)}
    assert verdicts[65] == [True] * 4
    assert not all(verdicts[9]) and any(verdicts[9])


def test_closing_on_nothing_is_unsound(can):
    assert judge(can, top_down(0.2, 0.0, 0.10)).verdict == "a pad closes on nothing"


def _without_timing(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "plan_ms"} for r in records]


def test_runs_repeat_exactly_with_one_or_two_workers():
    objects, planners = ["proc-heldout-0000", "proc-train-0003", "cylinder"], [DEFAULT_PLANNER, "centroid"]
    one = run(objects, planners, poses=2, bench_seed=5, max_views=2, workers=1)
    two = run(objects, planners, poses=2, bench_seed=5, max_views=2, workers=2)
    assert _without_timing(one) == _without_timing(two)
    assert len(one) == len(objects) * 2 * len(planners)
    assert all(r["verdict"] in VERDICTS or r["verdict"].startswith(("no grasp", "asked for")) for r in one)
    for r in one:   # the first of the ranked grasps is the one the episode is judged on
        assert (r["ranked_sound"][0] == r["success"]) if r["grasp"] else r["ranked_sound"] == []
        assert len(r["ranked_score_parts"]) == len(r["ranked_sound"])
    assert any(r["ranked_score_parts"] and "friction" in r["ranked_score_parts"][0] for r in one
               if r["planner"] == DEFAULT_PLANNER)
    s = summarize(one)
    for p in planners:
        mine = [r for r in one if r["planner"] == p]
        assert s[p]["success"] == sum(r["success"] for r in mine)
        assert s[p]["first_view_success_rate"] == sum(r["success"] and r["views"] == 1 for r in mine) / len(mine)


def test_command_line_writes_report_and_summary(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "zgrasp.cli", "bench", "--offline", "--objects", "procedural:heldout:2",
                           "--planner", "min_width", "--workers", "1", "--id", "t", "--runs-dir", str(tmp_path)],
                          cwd=REPO, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "offline-t"
    summary = json.loads((out / "summary.json").read_text())
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert summary["planners"]["min_width"]["episodes"] == len(lines) == 2
    assert "| min_width | 2 |" in (out / "report.md").read_text()
    bad = subprocess.run([sys.executable, "-m", "zgrasp.bench.offline", "--planner", "nonsense"], cwd=REPO,
                         capture_output=True, text=True, timeout=120, check=False)
    assert bad.returncode == 2 and bad.stderr.strip().startswith("grasp bench --offline: unknown planner(s) nonsense")


def test_a_random_camera_is_drawn_from_its_seed_within_its_ranges():
    params = RandomCameraParams()
    base = np.array([0.5, 0.0, 0.0])
    target = base + [0.0, 0.0, params.target_height_m]
    cameras = [random_camera(params, base, seed) for seed in range(40)]
    again = random_camera(params, base, 7)
    assert np.array_equal(again.T_world_sensor, cameras[7].T_world_sensor) and again.width_px == cameras[7].width_px
    for c in cameras:
        eye, forward = c.T_world_sensor[:3, 3], c.T_world_sensor[:3, 2]
        offset = eye - target
        distance = float(np.linalg.norm(offset))
        assert params.distance_m[0] - 1e-9 <= distance <= params.distance_m[1] + 1e-9
        elevation = np.degrees(np.arcsin(offset[2] / distance))
        assert params.elevation_deg[0] - 1e-6 <= elevation <= params.elevation_deg[1] + 1e-6
        np.testing.assert_allclose(forward, -offset / distance, atol=1e-9)      # looking at the target
        assert (c.width_px, c.height_px, c.hfov_deg) in [tuple(s) for s in params.sensors_px_deg]
    assert len({(c.width_px, c.unorganised) for c in cameras}) > 4            # the draws differ


def test_an_unorganised_delivery_is_the_valid_points_shuffled():
    points = np.arange(2 * 3 * 3, dtype=np.float32).reshape(2, 3, 3)
    points[0, 1] = np.nan
    assert delivered(points, False, 0) is points
    flat = delivered(points, True, 3)
    assert flat.shape == (5, 3)
    valid = points.reshape(-1, 3)[np.isfinite(points.reshape(-1, 3)).all(axis=1)]
    assert sorted(map(tuple, flat)) == sorted(map(tuple, valid)) and not np.array_equal(flat, valid)


def test_random_cameras_run_repeatably_and_say_which_camera_each_episode_had():
    objects = ["proc-train-0003", "cylinder"]
    one = run(objects, [DEFAULT_PLANNER], poses=2, bench_seed=4, max_views=2, workers=1, cameras="random")
    assert _without_timing(one) == _without_timing(
        run(objects, [DEFAULT_PLANNER], poses=2, bench_seed=4, max_views=2, workers=1, cameras="random"))
    sensors = [tuple(s[:2]) for s in RandomCameraParams().sensors_px_deg]
    assert all((r["camera"]["width_px"], r["camera"]["height_px"]) in sensors for r in one)
    assert len({tuple(r["camera"]["eye_m"]) for r in one}) == len(one)
    survey = run(objects, [DEFAULT_PLANNER], poses=2, bench_seed=4, max_views=2, workers=1)
    assert all("camera" not in r for r in survey)
    with pytest.raises(ValueError, match="cameras must be one of survey, random"):
        Evaluator(cameras="ceiling")


def test_the_evaluator_renders_with_the_random_cameras_sensor_and_delivery():
    ev = Evaluator(cameras="random")
    seed = next(s for s in range(100) if random_camera(ev.random_cameras, np.zeros(3), s).unorganised)
    _, T_object, world = ev.place("cylinder", seed)
    scene = [*ev.table_meshes(), world]
    camera = random_camera(ev.random_cameras, T_object[:3, 3], seed)
    points, _ = ev.cloud(scene, camera.T_world_sensor, seed, 0, camera)
    assert points.ndim == 2 and np.isfinite(points).all() and len(points) > 1000
    organised = replace(camera, unorganised=False)
    image, _ = ev.cloud(scene, camera.T_world_sensor, seed, 0, organised)
    assert image.shape == (camera.height_px, camera.width_px, 3)
    assert len(points) == int(np.isfinite(image).all(axis=2).sum())
