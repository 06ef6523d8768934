"""Faults under ``grasp up``: kill -9 a service mid-episode, restart the router, Ctrl-C mid-episode.

One real ``grasp up`` (router + six services, restart supervision) and the real ``grasp run``
command line; the kills land while the executive is in a known phase (from its events).
"""

from __future__ import annotations

import json
import re
import signal

import pytest
from rerun.chunk import RrdReader

from tests.zgrasp.up import EPISODE_TIMEOUT_S, READY_TIMEOUT_S, Up, assert_recorded, finished, kill_mid_episode
from zgrasp.common.keys import Keys
from zgrasp.common.transport import wait_alive, wait_gone

# service -> (the executive phase during which it is killed, the phase the episode then fails in):
# the arm and the sim die while executing a move; the planner, the gripper and the camera die in the phase
# before the one that needs them.
KILLS = {
    "arm": ("pregrasp", "pregrasp"),
    "sim": ("lift", "lift"),
    "planner": ("look", "plan"),
    "gripper": ("approach", "close"),
    "camera": ("survey", "look"),
}


@pytest.fixture(scope="module")
def up(tmp_path_factory):
    u = Up(tmp_path_factory.mktemp("faults"), "--set", "restart_backoff_initial_s=0.5")
    try:
        u.wait_ready()
        yield u
    finally:
        u.close()


@pytest.mark.parametrize("service", list(KILLS))
def test_a_service_killed_mid_episode_leaves_a_full_record(up, service):
    kill_phase, failed_phase = KILLS[service]
    run, result = kill_mid_episode(up, service, kill_phase)
    assert run.returncode == 1 and not result["success"]
    assert result["failure_phase"] == failed_phase, result["failure_reason"]
    assert re.search(rf"\b{service}\b", result["failure_reason"]), result["failure_reason"]
    assert_recorded(up, result)
    up.wait_ready([service])  # the supervisor brought it back
    log = up.log_path.read_text()
    assert re.search(rf"\[supervisor\] {service} died \(killed by signal 9\); restarting it", log), log[-2000:]
    assert re.search(rf"\[supervisor\] {service} restarted \(pid \d+", log), log[-2000:]


def test_the_executive_killed_mid_episode_still_gets_its_record_from_the_supervisor(up):
    """The one process that writes records dies: the supervisor writes the result, the index line and
    the recording from the other services' finished parts, then restarts the executive."""
    earlier = {ev.episode_id for ev in up.events.messages}
    run = up.run(seed=0)
    started = up.events.wait_for(lambda ev: ev.phase == "approach" and ev.detail == "start"
                                 and ev.episode_id not in earlier, EPISODE_TIMEOUT_S)
    assert started is not None, "the episode never reached the approach"
    up.kill("executive")
    _, err = run.communicate(timeout=EPISODE_TIMEOUT_S)
    assert run.returncode == 2 and "executive" in err, err
    up.wait_ready(["executive"])   # restarted only after the supervisor wrote the record
    episode_dir = up.runs_dir / started.episode_id
    result = json.loads((episode_dir / "result.json").read_text())
    assert not result["success"] and result["failure_phase"] == "approach", result
    assert "the executive died (killed by signal 9)" in result["failure_reason"], result["failure_reason"]
    index = [json.loads(line)["episode_id"] for line in (up.runs_dir / "index.jsonl").read_text().splitlines()]
    assert index.count(started.episode_id) == 1
    entities = {str(chunk.entity_path) for chunk in RrdReader(episode_dir / "episode.rrd").stream()}
    assert any(e.startswith("/sim/") for e in entities) and any(e.startswith("/camera/") for e in entities), entities
    assert result["recording"] == str(episode_dir / "episode.rrd")


def test_the_next_episode_succeeds_on_the_restarted_services(up):
    result = finished(up.run(seed=0))
    assert result["success"], f"{result['failure_phase']}: {result['failure_reason']}"
    assert_recorded(up, result)


def test_router_restart_services_reconnect_and_the_next_episode_succeeds(up):
    probe = Keys(up.robot).alive("executive")
    up.kill("router")
    assert wait_gone(up.session, [probe], READY_TIMEOUT_S) == []
    assert wait_alive(up.session, [probe], READY_TIMEOUT_S) == [], "the test's own session did not reconnect"
    up.wait_ready()
    result = finished(up.run(seed=0))
    assert result["success"], f"{result['failure_phase']}: {result['failure_reason']}"
    assert_recorded(up, result)
    assert "[supervisor] router died (killed by signal 9); restarting it" in up.log_path.read_text()


def test_ctrl_c_mid_episode_stops_the_stack_after_the_episode_is_recorded(up):
    """Last: it stops the module's stack."""
    earlier = {ev.episode_id for ev in up.events.messages}
    run = up.run(seed=0)
    started = up.events.wait_for(lambda ev: ev.phase == "approach" and ev.episode_id not in earlier, EPISODE_TIMEOUT_S)
    assert started is not None, "the episode never reached the approach"
    up.proc.send_signal(signal.SIGINT)
    result = finished(run)
    assert result["episode_id"] == started.episode_id
    assert_recorded(up, result)
    assert up.proc.wait(timeout=READY_TIMEOUT_S) == 0
