"""Faults under ``grasp up``: kill -9 a service mid-episode, restart the router.

One real ``grasp up`` (router + six services, restart supervision) and the real ``grasp run``
command line; the kills land while the executive is in a known phase (from its events).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from common.keys import SERVICES, Keys
from common.messages import EpisodeEvent
from common.transport import open_session, wait_alive, wait_gone
from tests.common.inbox import Inbox
from zgrasp.stack import free_loopback_endpoint

READY_TIMEOUT_S = 240.0
EPISODE_TIMEOUT_S = 180.0
# service -> (the executive phase during which it is killed, the phase the episode then fails in):
# the arm and the sim die while executing a move; the planner and the gripper die in the phase
# before the one that needs them.
KILLS = {
    "arm": ("pregrasp", "pregrasp"),
    "sim": ("lift", "lift"),
    "planner": ("look", "plan"),
    "gripper": ("approach", "close"),
}


def grasp(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "zgrasp.cli", *args], text=True, **kw)


def children(pid: int) -> dict[str, int]:
    """``{process name: pid}`` of the processes ``grasp up`` started (``… serve NAME …``)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid and b"serve" in argv:
            found[argv[argv.index(b"serve") + 1].decode()] = int(entry.name)
    return found


class Up:
    """A running ``grasp up`` and a client session on its router."""

    def __init__(self, tmp: Path):
        self.robot, self.router = f"ft{os.getpid()}", free_loopback_endpoint()
        self.runs_dir, self.log_path = tmp / "runs", tmp / "up.log"
        self.log = open(self.log_path, "w")
        self.proc = grasp("up", "--robot", self.robot, "--router", self.router, "--runs-dir", str(self.runs_dir),
                          "--set", "restart_backoff_initial_s=0.5", stdout=self.log, stderr=subprocess.STDOUT)
        self.keys = Keys(self.robot)
        self.session = open_session(self.router)
        self.events = Inbox(self.session, self.keys.executive_events, EpisodeEvent)

    def wait_ready(self, services=SERVICES) -> None:
        missing = wait_alive(self.session, [self.keys.alive(s) for s in services], READY_TIMEOUT_S)
        assert not missing, f"not alive: {missing}\n{self.log_path.read_text()[-3000:]}"

    def kill(self, name: str) -> None:
        os.kill(children(self.proc.pid)[name], signal.SIGKILL)

    def run(self, seed: int = 0) -> subprocess.Popen:
        return grasp("run", "--robot", self.robot, "--router", self.router, "--runs-dir", str(self.runs_dir),
                     "--object", "water_bottle", "--seed", str(seed), "--json", stdout=subprocess.PIPE,
                     stderr=subprocess.PIPE)

    def close(self) -> None:
        self.session.close()
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=60)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
            self.log.close()


@pytest.fixture(scope="module")
def up(tmp_path_factory):
    u = Up(tmp_path_factory.mktemp("faults"))
    try:
        u.wait_ready()
        yield u
    finally:
        u.close()


def finished(run: subprocess.Popen) -> dict:
    out, err = run.communicate(timeout=EPISODE_TIMEOUT_S)
    assert out.strip(), f"grasp run printed no result (exit {run.returncode}): {err}"
    return json.loads(out)


def assert_recorded(up: Up, result: dict) -> None:
    """result.json, the index line and a readable episode.rrd holding the executive's events."""
    episode_dir = up.runs_dir / result["episode_id"]
    assert json.loads((episode_dir / "result.json").read_text()) == result
    index = [json.loads(line)["episode_id"] for line in (up.runs_dir / "index.jsonl").read_text().splitlines()]
    assert index.count(result["episode_id"]) == 1
    entities = {str(chunk.entity_path) for chunk in RrdReader(episode_dir / "episode.rrd").stream()}
    assert any(e.startswith("/executive/") for e in entities), entities


@pytest.mark.parametrize("service", list(KILLS))
def test_a_service_killed_mid_episode_leaves_a_full_record(up, service):
    kill_phase, failed_phase = KILLS[service]
    earlier = {ev.episode_id for ev in up.events.messages}
    run = up.run()
    started = up.events.wait_for(lambda ev: ev.phase == kill_phase and ev.detail == "start"
                                 and ev.episode_id not in earlier, EPISODE_TIMEOUT_S)
    assert started is not None, f"the episode never reached {kill_phase}"
    up.kill(service)
    result = finished(run)
    assert run.returncode == 1 and not result["success"]
    assert result["episode_id"] == started.episode_id
    assert result["failure_phase"] == failed_phase, result["failure_reason"]
    assert re.search(rf"\b{service}\b", result["failure_reason"]), result["failure_reason"]
    assert_recorded(up, result)
    up.wait_ready([service])  # the supervisor brought it back
    log = up.log_path.read_text()
    assert re.search(rf"\[supervisor\] {service} died \(killed by signal 9\); restarting it", log), log[-2000:]
    assert re.search(rf"\[supervisor\] {service} restarted \(pid \d+", log), log[-2000:]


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
