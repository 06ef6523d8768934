"""Paths and ownership over a real stack: the executive alone names an episode's files, inside its
runs directory; while an episode runs only its executive commands the robot or ends its recordings."""

from __future__ import annotations

import json
import subprocess
import sys
import threading

import pytest
from rerun.chunk import RrdReader

from tests.common.inbox import Inbox, wait_matching
from zgrasp.common.keys import Keys
from zgrasp.common.messages import (
    EpisodeEvent,
    EpisodeRequest,
    EpisodeResult,
    GripperCommand,
    GripperResult,
    SceneInfo,
    SceneReset,
)
from zgrasp.common.recording import part_path
from zgrasp.common.transport import RemoteError, alive_keys, publisher, request, wait_alive, wait_gone

EPISODE_TIMEOUT_S = 300.0
READY_S = 60.0  # bounds on event waits on a loaded machine, not timing assertions
RECORDED = ("sim", "camera", "planner", "arm", "gripper", "executive")


def run(client, stack, **kw) -> EpisodeResult:
    return request(client, Keys(stack.robot).executive_run, EpisodeRequest(**kw), EpisodeResult, timeout_s=EPISODE_TIMEOUT_S)


def entity_paths(rrd) -> set[str]:
    return {str(chunk.entity_path) for chunk in RrdReader(rrd).stream()}


@pytest.mark.parametrize("kw, problem", [
    ({"episode_id": "/anywhere/else"}, "episode id"),
    ({"episode_id": "../../escaped"}, "episode id"),
    ({"runs_dir": "/tmp/zgrasp-elsewhere"}, "outside"),
    ({"runs_dir": "../escaped"}, "outside"),
    ({"object": "../../escaped"}, "object name"),
    ({"planner": "../../escaped"}, "planner"),
])
def test_requests_naming_paths_outside_the_runs_directory_are_refused(client, stack, runs_root, kw, problem):
    before = sorted(p for p in runs_root.parent.parent.rglob("*"))
    with pytest.raises(RemoteError) as e:
        run(client, stack, **{"object": "box", **kw})
    assert e.value.code == "bad_request" and problem in e.value.message
    assert sorted(p for p in runs_root.parent.parent.rglob("*")) == before  # nothing made anywhere


def test_grasp_run_with_a_dotdot_object_creates_nothing_outside_runs(stack, runs_root, tmp_path):
    out = subprocess.run([sys.executable, "-m", "zgrasp.cli", "run", "--object", "../../../../escaped", "--robot",
                          stack.robot, "--router", stack.router, "--runs-dir", str(runs_root)],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert list(tmp_path.iterdir()) == [] and not (runs_root / "../../../../escaped").resolve().exists()


def raw_event(fields: dict) -> bytes:
    return json.dumps({"schema": EpisodeEvent.SCHEMA, "version": 1, "fields": fields, "arrays": []}).encode()


def test_a_forged_begin_with_a_path_writes_only_under_each_services_runs_directory(client, stack, runs_root, tmp_path):
    keys = Keys(stack.robot)
    pub = client.declare_publisher(keys.executive_events)
    assert wait_matching(pub, READY_S)
    target = tmp_path / "forged-target"
    pub.put(b"", attachment=raw_event({"episode_id": "../../forged", "phase": "begin", "recording_id": "r1"}))
    pub.put(b"", attachment=raw_event({"episode_id": "forged", "phase": "begin", "recording_id": "r2",
                                       "episode_dir": str(target), "runs_subdir": "../.."}))
    pub.put(b"", attachment=raw_event({"episode_id": "forged", "phase": "begin", "recording_id": "r3",
                                       "episode_dir": str(target)}))   # events have no path field: dropped
    pub.put(b"", attachment=raw_event({"episode_id": "forged", "phase": "begin", "recording_id": "r4"}))
    tokens = [keys.recording(s) for s in RECORDED]
    assert wait_alive(client, tokens, READY_S) == []   # the last begin was followed: parts are open
    pub.put(b"", attachment=raw_event({"episode_id": "forged", "phase": "end"}))
    assert wait_gone(client, tokens, READY_S) == []
    assert not target.exists() and not (runs_root / "../../forged").resolve().exists()
    assert {p.name for p in (runs_root / "forged" / "parts").iterdir()} == {f"{s}.rrd" for s in RECORDED}
    pub.undeclare()


def test_a_second_client_cannot_command_the_robot_or_end_the_recording_mid_episode(client, stack, runs_root):
    keys = Keys(stack.robot)
    begins: list[dict] = []
    raw = client.declare_subscriber(keys.executive_events, lambda s: begins.append(json.loads(s.attachment.to_bytes())))
    events = Inbox(client, keys.executive_events, EpisodeEvent)
    forge = publisher(client, keys.executive_events)
    assert wait_matching(forge.publisher, READY_S)
    outcome: dict = {}
    episode = threading.Thread(target=lambda: outcome.update(result=run(client, stack, object="water_bottle", seed=0)))
    episode.start()
    try:
        assert events.wait_for(lambda e: e.phase == "survey", EPISODE_TIMEOUT_S) is not None
        begin = next(h for h in begins if h["fields"]["phase"] == "begin")
        lease_id = begin["lease"]["id"]
        forged_end = raw_event({"episode_id": begin["fields"]["episode_id"], "phase": "end"})
        forge.publisher.put(b"", attachment=forged_end)                         # no credential
        forge.publisher.put(b"", attachment=forged_end[:-1] + f',"lease":{{"id":"{lease_id}","key":"{lease_id}"}}}}'.encode())
        for key, msg, model in ((keys.gripper_command, GripperCommand(action="open"), GripperResult),
                                (keys.sim("reset"), SceneReset(object="box"), SceneInfo)):
            with pytest.raises(RemoteError) as e:
                request(client, key, msg, model, timeout_s=READY_S)
            assert e.value.code == "lease_held" and begin["fields"]["episode_id"] in e.value.message
        assert sorted(alive_keys(client, keys.prefix + "/recording/*")) == sorted(keys.recording(s) for s in RECORDED)
    finally:
        episode.join(EPISODE_TIMEOUT_S)
        raw.undeclare()
        events.close()
    result = outcome["result"]
    assert "lease" not in result.failure_reason
    assert result.success == bool(result.verdict.get("held")), result
    rrd = runs_root / result.episode_id / "episode.rrd"
    assert {"/sim/verdict", "/gripper/width_m", "/camera/seq"} <= entity_paths(rrd)  # parts ran to the real end
    assert all(part_path(rrd.parent, s).exists() for s in RECORDED)
    # the lease ended with the episode: the robot is anyone's again
    assert request(client, keys.gripper_command, GripperCommand(action="open"), GripperResult, timeout_s=READY_S).ok
