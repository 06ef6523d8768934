"""``grasp replay``: which recording it opens for an episode id, a bench episode or a path, checked
with ``--print-path`` (no viewer is started) and read back with Rerun's own loader."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
import rerun as rr
from rerun.chunk import RrdReader

from zgrasp.common.recording import EpisodeRecorder, merge_parts, rerun_cli
from zgrasp.services.executive.blueprint import episode_blueprint

EPISODE = "20261216-120000-box-s0-abcd"
BENCH_EPISODE = "box-p0-force_balance"


def record_episode(episode_dir, recording_id: str) -> None:
    """An episode recording as the services write it: one part per service, the executive's blueprint, merged."""
    recorders = {name: EpisodeRecorder(name) for name in ("sim", "planner", "executive")}
    for rec in recorders.values():
        rec.begin(episode_dir.name, recording_id, str(episode_dir), time.time())
    recorders["executive"].with_stream(lambda stream: stream.send_blueprint(episode_blueprint()))
    recorders["sim"].log("object/mesh", rr.Points3D([[0.5, 0.0, 0.05]]))
    recorders["planner"].log("xoy/concave_hull", rr.LineStrips2D([[[0, 0], [0.05, 0], [0.05, 0.07]]]))
    recorders["executive"].log("events", rr.TextLog("done: success"))
    for rec in recorders.values():
        rec.end()
    merge_parts(episode_dir)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    record_episode(runs / EPISODE, "rec-episode")
    record_episode(runs / "bench-paper" / BENCH_EPISODE, "rec-bench")
    return runs


def replay(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "zgrasp.cli", "replay", *args], capture_output=True, text=True,
                          timeout=120, check=False)


@pytest.mark.parametrize("target, recording_id", [(EPISODE, "rec-episode"), (BENCH_EPISODE, "rec-bench")])
def test_an_episode_id_opens_its_merged_recording(runs, target, recording_id):
    out = replay(target, "--runs-dir", str(runs), "--print-path")
    assert out.returncode == 0, out.stderr
    path = out.stdout.strip()
    expected = runs / EPISODE if target == EPISODE else runs / "bench-paper" / BENCH_EPISODE
    assert path == str(expected / "episode.rrd")
    reader = RrdReader(path)
    assert [r.recording_id for r in reader.recordings()] == [recording_id]
    assert reader.blueprints(), "the episode's blueprint is not in what replay opens"
    entities = {str(chunk.entity_path) for chunk in reader.stream()}
    assert {"/sim/object/mesh", "/planner/xoy/concave_hull", "/executive/events"} <= entities
    verify = subprocess.run([rerun_cli(), "rrd", "verify", path], capture_output=True, text=True, timeout=120,
                            check=False)
    assert verify.returncode == 0, verify.stderr                  # the viewer's loader accepts it


def test_a_path_to_an_rrd_is_opened_as_it_is(runs):
    direct = runs / EPISODE / "episode.rrd"
    out = replay(str(direct), "--runs-dir", str(runs / "elsewhere"), "--print-path")
    assert out.returncode == 0 and out.stdout.strip() == str(direct)


def test_an_unknown_episode_is_one_clear_line_and_exit_2(runs):
    out = replay("no-such-episode", "--runs-dir", str(runs), "--print-path")
    assert out.returncode == 2 and out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "no-such-episode" in lines[0] and "index.jsonl" in lines[0], out.stderr


def test_a_part_alone_is_not_an_episode_recording(runs, tmp_path):
    """An episode still being recorded has parts but no merged episode.rrd yet: nothing to open."""
    rec = EpisodeRecorder("sim")
    rec.begin("open-episode", "rec-open", str(tmp_path / "open-episode"), time.time())
    rec.end()
    out = replay("open-episode", "--runs-dir", str(tmp_path), "--print-path")
    assert out.returncode == 2 and "open-episode" in out.stderr
