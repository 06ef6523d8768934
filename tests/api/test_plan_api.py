"""``from zgrasp import plan``: the planner as a function, the same answer as ``grasp plan``."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.planner import scenes as S

README = Path(__file__).resolve().parents[2] / "README.md"
TABLE_HEIGHT_M = 0.75


@pytest.fixture(scope="module")
def bottle_cloud():
    scene = S.Scene([S.on_table(S.bottle(), TABLE_HEIGHT_M, yaw_rad=0.4)], TABLE_HEIGHT_M)
    T = S.orbit_pose((0.0, 0.0, TABLE_HEIGHT_M + 0.1), 0.55, 40, 15)
    return S.render(scene, T, S.Noise(), seed=3)


def test_plan_gives_ranked_grasps_best_first(bottle_cloud):
    from zgrasp import plan

    points, T = bottle_cloud
    result = plan(points, T, k=5)
    assert result.kind == "grasp", result.reason
    scores = [g.score for g in result.ranked_grasps]
    assert 2 <= len(scores) <= 5
    assert scores == sorted(scores, reverse=True)
    assert all(g.score_parts for g in result.ranked_grasps)
    assert any(c.outcome != "chosen" for c in result.trace.candidates)  # rejections carry their reason
    fewer = plan(points, T, k=2)
    assert len(fewer.ranked_grasps) <= 2
    np.testing.assert_allclose(fewer.ranked_grasps[0].T_world_tcp, result.ranked_grasps[0].T_world_tcp)


def test_plan_is_the_same_as_grasp_plan_offline(bottle_cloud, tmp_path):
    from zgrasp import plan

    points, T = bottle_cloud
    np.savez(tmp_path / "cloud.npz", points=points, T_world_sensor=T)
    out = subprocess.run([sys.executable, "-m", "zgrasp.cli", "plan", str(tmp_path / "cloud.npz"), "--json"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    cli = json.loads(out.stdout)
    api = plan(points, T).to_dict()
    assert cli["kind"] == api["kind"]
    assert len(cli["grasps"]) == len(api["grasps"])
    for a, b in zip(cli["grasps"], api["grasps"]):
        np.testing.assert_allclose(a["T_world_tcp"], b["T_world_tcp"], atol=1e-9)


def test_an_unorganised_cloud_plans_too(bottle_cloud):
    from zgrasp import plan

    points, T = bottle_cloud
    flat = points.reshape(-1, 3)
    result = plan(flat[np.isfinite(flat).all(axis=1)], T)
    assert result.kind == "grasp", result.reason


@pytest.mark.parametrize("bad, error", [
    (lambda p, T: (np.nan_to_num(p).astype(np.int32), T), ValueError),
    (lambda p, T: (p, T * 2.0), ValueError),
    (lambda p, T: (p[..., :2], T), ValueError),
])
def test_bad_input_is_a_value_error(bottle_cloud, bad, error):
    from zgrasp import plan

    with pytest.raises(error):
        plan(*bad(*bottle_cloud))


def test_unknown_planner_and_bad_k_are_refused(bottle_cloud):
    from zgrasp import plan

    with pytest.raises(KeyError, match="multi_approach"):
        plan(*bottle_cloud, planner="no_such_planner")
    with pytest.raises(ValueError, match="k must be"):
        plan(*bottle_cloud, k=0)


def test_the_readme_example_runs(bottle_cloud, tmp_path, monkeypatch):
    """The README's Python API example, run as written on a cloud file."""
    block = re.search(r"## Python API.*?```python\n(.*?)```", README.read_text(), re.S)
    assert block, "README has no '## Python API' section with a python block"
    points, T = bottle_cloud
    np.savez(tmp_path / "cloud.npz", points=points, T_world_sensor=T)
    monkeypatch.chdir(tmp_path)
    printed = subprocess.run([sys.executable, "-c", block.group(1)], capture_output=True, text=True, timeout=120)
    assert printed.returncode == 0, printed.stderr
    assert "grasp" in printed.stdout
