"""The bench report: lift and hold from the executive's parameters, success per procedural category,
and the planner-only evaluation's tables beside the physics results."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

from zgrasp.bench.episodes import BenchDir, Manifest, make_episodes
from zgrasp.bench.offline import main as offline_main
from zgrasp.bench.report import write_report
from zgrasp.common.messages import EpisodeResult
from zgrasp.services.sim import procedural

ROOT = Path(__file__).resolve().parents[2]
OBJECTS = ["proc-heldout-0000", "proc-heldout-0001", "proc-heldout-0002", "cylinder"]


def _bench(tmp: Path, held: dict[str, bool]) -> BenchDir:
    bench = BenchDir(tmp, "report-test")
    episodes = make_episodes(["force_balance"], OBJECTS, 1, 0)
    bench.write_manifest(Manifest(bench_id="report-test", planners=["force_balance"], objects=OBJECTS, poses=1, seed=0,
                                  max_views=2, episodes=episodes, commands=["grasp bench (test)"]))
    for ep in episodes:
        ok = held[ep.object]
        bench.write_result(ep, EpisodeResult(episode_id=ep.episode_id, object=ep.object, seed=ep.seed, success=ok,
                                             views_used=1, failure_phase="" if ok else "verdict",
                                             failure_reason="" if ok else "slipped during the hold"))
    return bench


def test_report_reads_lift_and_hold_tables_categories_and_adds_the_offline_run(tmp_path):
    held = {"proc-heldout-0000": True, "proc-heldout-0001": False, "proc-heldout-0002": True, "cylinder": True}
    bench = _bench(tmp_path, held)
    assert offline_main(["--objects", "proc-heldout-0000,cylinder", "--planner", "centroid", "--workers", "1",
                         "--id", "r1", "--runs-dir", str(tmp_path)]) == 0
    report_path, _ = write_report([bench], offline_dirs=[tmp_path / "offline-r1"])
    report = report_path.read_text()

    executive = tomllib.loads((ROOT / "config" / "executive.toml").read_text())
    assert f"a {executive['lift_m']:g} m lift and a {executive['hold_s']:g} s hold" in report
    assert "issue 5" not in report and "Goals" not in report

    # success per category: each procedural object's category from its seed, the cylinder under "library"
    per_category: dict[str, list[bool]] = {"library": [held["cylinder"]]}
    for name in OBJECTS[:3]:
        category = procedural.generate(procedural.split_seed("heldout", int(name[-4:])))[0]
        per_category.setdefault(category, []).append(held[name])
    section = report.split("## Success per category", 1)[1].split("\n## ", 1)[0]
    for category, outcomes in per_category.items():
        assert f"| {category} | {len(outcomes)} | {100 * sum(outcomes) / len(outcomes):.0f}% |" in section

    offline = json.loads((tmp_path / "offline-r1" / "summary.json").read_text())["planners"]["centroid"]
    assert "## Planner-only evaluation offline-r1" in report
    assert f"| centroid | 2 | {100 * offline['success_rate']:.1f}% |" in report
