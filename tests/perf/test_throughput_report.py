"""Issue 12: the bench report states throughput as episodes per wall minute per CPU core."""

from __future__ import annotations

import json
import os
from pathlib import Path

from zgrasp.bench.episodes import BenchDir, Manifest, make_episodes
from zgrasp.bench.report import BenchData

OBJECTS = ["box", "mug"]


def test_throughput_is_episodes_run_per_wall_minute_per_core(tmp_path: Path):
    bench = BenchDir(tmp_path, "throughput-test")
    episodes = make_episodes(["force_balance"], OBJECTS, 3, 0)
    bench.write_manifest(Manifest(bench_id="throughput-test", planners=["force_balance"], objects=OBJECTS, poses=3,
                                  seed=0, max_views=2, episodes=episodes, commands=["grasp bench (test)"]))
    sessions = [{"executives": 1, "episodes_run": 4, "wall_s": 90.0}, {"executives": 2, "episodes_run": 2, "wall_s": 30.0}]
    (bench.path / "sessions.jsonl").write_text("".join(json.dumps(s) + "\n" for s in sessions))
    data = BenchData([bench])
    assert abs(data.episodes_per_min_per_core - 6 / 2.0 / os.cpu_count()) < 1e-12  # 6 episodes in 2 minutes


def test_no_session_no_throughput(tmp_path: Path):
    bench = BenchDir(tmp_path, "empty-test")
    bench.write_manifest(Manifest(bench_id="empty-test", planners=["force_balance"], objects=OBJECTS, poses=1, seed=0,
                                  max_views=2, episodes=make_episodes(["force_balance"], OBJECTS, 1, 0)))
    assert BenchData([bench]).episodes_per_min_per_core is None
