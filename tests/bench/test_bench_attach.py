"""``grasp bench --attach``: the bench uses executives it finds by liveliness on a router it did not start."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from zgrasp.bench.episodes import BenchDir
from zgrasp.stack import Stack, free_loopback_endpoint

ROOT = Path(__file__).resolve().parents[2]


def test_attach_runs_on_a_stack_started_elsewhere(tmp_path):
    router = free_loopback_endpoint()
    robot = f"ext{os.getpid()}"
    elsewhere = tmp_path / "elsewhere"   # the other machine's own runs directory
    with Stack(robot=robot, router=router, log_dir=tmp_path / "logs", runs_dir=elsewhere):
        cmd = [sys.executable, "-m", "zgrasp.cli", "bench", "--attach", "--router", router, "--workers", "0",
               "--objects", "box", "--poses", "2", "--planner", "centroid", "--bench-id", "attach",
               "--runs-dir", str(tmp_path)]
        done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"on 1 executive(s): {robot}" in done.stderr
    bench = BenchDir(tmp_path, "attach")
    manifest = bench.read_manifest()
    results = [bench.read_result(e) for e in manifest.episodes]
    assert len(results) == 2 and all(r is not None and r.planner == "centroid" for r in results)
    remote = BenchDir(elsewhere, "attach")   # the executive wrote its own record where it runs
    assert all(remote.read_result(e) is not None for e in manifest.episodes)
    summary = json.loads((bench.path / "summary.json").read_text())
    assert summary["planners"]["centroid"]["episodes"] == 2
    assert json.loads((bench.path / "sessions.jsonl").read_text().splitlines()[-1])["robots"] == [robot]
