"""``grasp plan`` through the real console script, as a subprocess: the JSON contract and bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.planner.shapes import ranked_in_order
from zgrasp.services.planner.sample import sample_cloud

GRASP = str(Path(sys.executable).parent / "grasp")

TOP_KEYS = {"kind", "grasp", "next_view", "reason", "timing_ms", "grasps", "next_views"}
GRASP_KEYS = {"T_world_tcp", "width", "opening", "xoy_angle", "xoz_diff"}


def grasp_plan(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([GRASP, "plan", *args], capture_output=True, text=True, timeout=60)


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    points, T = sample_cloud(seed=0)
    folder = tmp_path_factory.mktemp("cli")
    np.savez(folder / "cloud.npz", points=points, T_world_sensor=T)
    (folder / "pose.json").write_text(json.dumps(T.tolist()))
    return folder, points, T


def test_plan_json_follows_the_contract(sample):
    folder, _, _ = sample
    out = grasp_plan(str(folder / "cloud.npz"), "--json")
    assert out.returncode == 0, out.stderr
    plan = json.loads(out.stdout)
    assert set(plan) == TOP_KEYS and plan["kind"] == "grasp"
    assert set(plan["grasp"]) == GRASP_KEYS and plan["next_view"] is None
    T = np.array(plan["grasp"]["T_world_tcp"])
    assert T.shape == (4, 4) and np.allclose(T[3], [0, 0, 0, 1]) and np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3))
    assert 0 < plan["grasp"]["width"] < plan["grasp"]["opening"] <= 0.085
    assert plan["timing_ms"]["total"] > 0 and "acquire" in plan["timing_ms"]
    ranked = plan["grasps"]
    assert len(ranked) >= 5, plan["reason"]                   # the default planner ranks top-k grasps
    assert ranked[0]["T_world_tcp"] == plan["grasp"]["T_world_tcp"]
    scores = [g["score"] for g in ranked]
    assert all(0 < s <= 1 for s in scores)
    assert ranked_in_order([g["approach"] for g in ranked], scores)
    assert all({"xoy_delta", "xoz_diff", "friction", "table_clearance", "com_offset"} <= set(g["score_parts"])
               for g in ranked)


def test_plan_reads_ply_and_pcd_with_a_pose_file(sample):
    import open3d as o3d

    folder, points, _ = sample
    flat = points.reshape(-1, 3)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(flat[np.isfinite(flat).all(axis=1)].astype(np.float64)))
    reference = json.loads(grasp_plan(str(folder / "cloud.npz"), "--json").stdout)["grasp"]["T_world_tcp"]
    for suffix in (".ply", ".pcd"):
        path = folder / f"cloud{suffix}"
        o3d.io.write_point_cloud(str(path), cloud)
        out = grasp_plan(str(path), "--sensor-pose", str(folder / "pose.json"), "--json")
        assert out.returncode == 0, out.stderr
        plan = json.loads(out.stdout)
        assert plan["kind"] == "grasp"
        np.testing.assert_allclose(plan["grasp"]["T_world_tcp"], reference, atol=2e-3)


def test_plan_without_json_prints_a_summary(sample):
    out = grasp_plan(str(sample[0] / "cloud.npz"))
    assert out.returncode == 0 and out.stdout.startswith("grasp:") and "width" in out.stdout


def test_params_and_set_override(sample, tmp_path):
    folder = sample[0]
    params = tmp_path / "p.toml"
    params.write_text("grasp_range_m = 0.05\n")   # narrower than the 60 mm box: no zone
    out = grasp_plan(str(folder / "cloud.npz"), "--params", str(params), "--json")
    assert out.returncode == 0 and json.loads(out.stdout)["kind"] == "next_view"
    out = grasp_plan(str(folder / "cloud.npz"), "--params", str(params), "--set", "max_views=1", "--json")
    assert json.loads(out.stdout)["kind"] == "no_grasp"


def test_rrd_recording_holds_the_papers_panels(sample, tmp_path):
    from rerun.chunk import RrdReader

    rrd = tmp_path / "plan.rrd"
    out = grasp_plan(str(sample[0] / "cloud.npz"), "--json", "--rrd", str(rrd))
    assert out.returncode == 0, out.stderr
    paths = {str(chunk.entity_path) for chunk in RrdReader(rrd).stream()}
    for entity in ("/planner/world/sensor/filtered_cloud", "/planner/world/object_cloud", "/planner/object_frame/points",
                   "/planner/xoy/projection", "/planner/xoy/concave_hull", "/planner/xoy/crossings",
                   "/planner/xoy/graspable_zone", "/planner/force_balance/delta", "/planner/xoy/best_region",
                   "/planner/xoy/fitted_lines", "/planner/xoz/boundary_left", "/planner/world/grasp/hand",
                   *(f"/planner/world/ranked/{k}/hand" for k in range(5))):
        assert entity in paths, entity
    assert all(p.startswith("/planner") or p.startswith("/__") for p in paths)


def write_bad_inputs(folder: Path, points: np.ndarray, T: np.ndarray) -> dict[str, list[str]]:
    """name -> argv of a bad input (each must exit 2 with one line)."""
    def npz(name: str, **arrays) -> str:
        np.savez(folder / name, **arrays)
        return str(folder / name)

    (folder / "garbage.npz").write_bytes(b"this is not a zip file")
    (folder / "garbage.ply").write_bytes(b"ply\nformat nonsense\n")
    (folder / "bad_pose.json").write_text("{ not json")
    (folder / "scaled_pose.json").write_text(json.dumps((T * np.diag([2, 2, 2, 1])).tolist()))
    shear = T.copy()
    shear[3] = [0, 0, 1, 1]
    mm_pose = T.copy()
    mm_pose[:3, 3] *= 1000
    return {
        "missing file": [str(folder / "absent.npz")],
        "unreadable npz": [str(folder / "garbage.npz")],
        "unreadable ply": [str(folder / "garbage.ply"), "--sensor-pose", str(folder / "pose.json")],
        "unknown format": [str(folder / "pose.json")],
        "no points array": [npz("nopoints.npz", cloud=points, T_world_sensor=T)],
        "empty cloud": [npz("empty.npz", points=np.zeros((0, 3), np.float32), T_world_sensor=T)],
        "all NaN": [npz("nan.npz", points=np.full_like(points, np.nan), T_world_sensor=T)],
        "wrong shape": [npz("shape.npz", points=points[..., :2], T_world_sensor=T)],
        "wrong dtype": [npz("dtype.npz", points=np.nan_to_num(points * 1000).astype(np.int32), T_world_sensor=T)],
        "millimetres": [npz("mm.npz", points=points * 1000, T_world_sensor=T)],
        "non-rigid pose": [npz("scaled.npz", points=points, T_world_sensor=T * np.diag([2, 2, 2, 1]))],
        "bad last row": [npz("shear.npz", points=points, T_world_sensor=shear)],
        "pose in mm": [npz("mmpose.npz", points=points, T_world_sensor=mm_pose)],
        "pose shape": [npz("pose33.npz", points=points, T_world_sensor=T[:3, :3])],
        "no pose": [npz("nopose.npz", points=points)],
        "unreadable pose json": [str(folder / "cloud.npz"), "--sensor-pose", str(folder / "bad_pose.json")],
        "non-rigid pose json": [str(folder / "cloud.npz"), "--sensor-pose", str(folder / "scaled_pose.json")],
        "unknown parameter": [str(folder / "cloud.npz"), "--set", "no_such_param=1"],
        "bad parameter value": [str(folder / "cloud.npz"), "--set", "voxel_size_m=-0.1"],
        "missing params file": [str(folder / "cloud.npz"), "--params", str(folder / "absent.toml")],
        "unknown flag": [str(folder / "cloud.npz"), "--frobnicate"],
    }


def test_every_bad_input_exits_2_with_one_line(sample):
    folder, points, T = sample
    cases = write_bad_inputs(folder, points, T)
    procs = {name: subprocess.Popen([GRASP, "plan", *argv, "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    text=True) for name, argv in cases.items()}
    for name, proc in procs.items():
        stdout, stderr = proc.communicate(timeout=60)
        assert proc.returncode == 2, f"{name}: exit {proc.returncode}, stderr {stderr!r}"
        lines = stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("grasp plan: "), f"{name}: {stderr!r}"
        assert "Traceback" not in stderr and stdout == "", name
