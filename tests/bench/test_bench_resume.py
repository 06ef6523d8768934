"""``grasp bench`` end to end over real stacks: killed halfway, resumed, nothing repeated or lost.

A 2-object x 2-pose bench runs as a subprocess on one stack, is SIGKILLed once its second result
file appears, and is resumed with the same ``--bench-id`` on two stacks (so the coordinator also
spreads episodes over two executives on one router). Afterwards: exactly the manifest's four
results, the two from before the kill untouched, no stack left behind by the killed run, and a
report whose numbers are the result files' numbers.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from zgrasp.bench.episodes import BenchDir
from zgrasp.bench.metrics import failure_category
from zgrasp.bench.reaper import start_time
from zgrasp.bench.runner import router_up
from zgrasp.common.messages import EpisodeResult
from zgrasp.services.planner.registry import DEFAULT_PLANNER

ROOT = Path(__file__).resolve().parents[2]
OBJECTS = "water_bottle,box"
BENCH_ID = "ci-resume"


def bench_cmd(runs: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "zgrasp.cli", "bench", "--bench-id", BENCH_ID, "--runs-dir", str(runs), *extra]


def result_files(bench_path: Path) -> list[Path]:
    return sorted(bench_path.glob("*/result.json"))


def wait_for(predicate, timeout_s: float, what: str, proc: subprocess.Popen | None = None) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"bench exited ({proc.returncode}) before {what}")
        time.sleep(0.2)
    pytest.fail(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def resumed_bench(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    bench = BenchDir(runs, BENCH_ID)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    first = subprocess.Popen(bench_cmd(runs, "--objects", OBJECTS, "--poses", "2", "--workers", "1"), cwd=ROOT, env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        wait_for(lambda: len(result_files(bench.path)) >= 2, 300, "the second result", first)
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first_log = first.communicate()[0]
    before = {p.parent.name: p.read_bytes() for p in result_files(bench.path)}
    session = json.loads((bench.path / "sessions.jsonl").read_text().splitlines()[-1])
    # the killed bench's reaper stops its stacks: every process gone, the router port free again
    wait_for(lambda: all(start_time(pid) is None for pid in session["pids"]), 30, "the killed bench's stack to exit")
    assert len(session["pids"]) == 7 and not router_up(session["router"])
    second = subprocess.run(bench_cmd(runs, "--workers", "2"), cwd=ROOT, env=env, capture_output=True, text=True,
                            timeout=400)
    return bench, before, first_log, second


def test_resumed_bench_has_every_episode_once(resumed_bench):
    bench, before, first_log, second = resumed_bench
    assert second.returncode == 0, second.stdout + second.stderr
    manifest = bench.read_manifest()
    assert len(manifest.episodes) == 4 and manifest.objects == OBJECTS.split(",") and manifest.poses == 2
    files = result_files(bench.path)
    assert sorted(p.parent.name for p in files) == sorted(e.episode_id for e in manifest.episodes)
    results = {e.key: bench.read_result(e) for e in manifest.episodes}
    assert all(r is not None for r in results.values()) and len(results) == 4
    assert 2 <= len(before) <= 3
    for episode_id, content in before.items():     # finished before the kill: never run again
        assert (bench.path / episode_id / "result.json").read_bytes() == content
    # each episode ran to a result exactly once in the bench's index (the executive appends one line per result)
    index = [json.loads(line) for line in (bench.path / "index.jsonl").read_text().splitlines()]
    assert sorted(row["episode_id"] for row in index) == sorted(e.episode_id for e in manifest.episodes)
    for e in manifest.episodes:
        assert (bench.episode_dir(e) / "episode.rrd").exists()
    assert f"{len(before)} already done" in second.stderr and "on 2 executive(s): sim0, sim1" in second.stderr


def test_report_numbers_match_the_result_files(resumed_bench):
    bench, _, _, second = resumed_bench
    manifest = bench.read_manifest()
    results = [EpisodeResult(**json.loads(p.read_text())) for p in result_files(bench.path)]
    summary = json.loads((bench.path / "summary.json").read_text())
    fb = summary["planners"][DEFAULT_PLANNER]
    held = sum(r.success for r in results)
    assert (fb["episodes"], fb["success"]) == (4, held)
    assert fb["views"] == {str(v): sum(r.views_used == v for r in results) for v in {r.views_used for r in results}}
    for obj in manifest.objects:
        mine = [r for r in results if r.object == obj]
        assert summary["objects"][DEFAULT_PLANNER][obj]["success"] == sum(r.success for r in mine)
    cats = {}
    for r in results:
        cats[failure_category(r)] = cats.get(failure_category(r), 0) + 1
    assert fb["categories"] == cats
    report = (bench.path / "report.md").read_text()
    assert f"**{held}/4 = {100 * held / 4:.1f}%**" in report
    assert "Results on disk: 4 of 4." in report
    assert "grasp bench --bench-id ci-resume" in report and "--objects water_bottle,box --poses 2" in report
    for png in ("success_by_object.png", "latency.png", "views.png"):
        assert (bench.path / png).stat().st_size > 1000
    for r in results:   # ground truth recorded at reset and close, force closure computed for every grasp
        assert "T_world_object" in r.ground_truth["reset"]
        if r.plan:
            assert r.episode_id in summary["force_closure"][DEFAULT_PLANNER]
    if summary["typical_episode"]:
        assert (bench.path / "xoy_search_curve.png").exists()
    assert f"{DEFAULT_PLANNER}: {held}/4 held" in second.stdout
