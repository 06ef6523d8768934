"""A real ``grasp up`` in a subprocess for the launcher and fault tests, and what they check on it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

from rerun.chunk import RrdReader

from tests.common.inbox import Inbox
from zgrasp.common.keys import SERVICES, Keys
from zgrasp.common.messages import EpisodeEvent
from zgrasp.common.transport import open_session, wait_alive
from zgrasp.stack import free_loopback_endpoint

READY_TIMEOUT_S = 240.0
EPISODE_TIMEOUT_S = 180.0


def grasp(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "zgrasp.cli", *args], text=True, **kw)


def children(pid: int) -> dict[str, int]:
    """``{process name: pid}`` of the processes ``grasp up`` started (``… serve NAME …``): its
    children, or its zygote's (``zgrasp/prefork.py``), whose command line is set as one string."""
    procs = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            argv = (entry / "cmdline").read_bytes().replace(b"\0", b" ").split()
        except (OSError, IndexError, ValueError):
            continue
        procs[int(entry.name)] = (ppid, argv)
    started = {p for p, (ppid, _) in procs.items() if ppid == pid}
    started |= {p for p, (ppid, _) in procs.items() if ppid in started}
    return {argv[argv.index(b"serve") + 1].decode(): p for p, (_, argv) in procs.items()
            if p in started and b"serve" in argv[:-1]}


class Up:
    """A running ``grasp up`` and a client session on its router."""

    def __init__(self, tmp: Path, *flags: str):
        self.robot, self.router = f"ft{os.getpid()}", free_loopback_endpoint()
        self.runs_dir, self.log_path = tmp / "runs", tmp / "up.log"
        self.log = open(self.log_path, "w")  # noqa: SIM115 (open for the life of grasp up, closed in close())
        self.proc = grasp("up", "--robot", self.robot, "--router", self.router, "--runs-dir", str(self.runs_dir),
                          *flags, stdout=self.log, stderr=subprocess.STDOUT)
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


def kill_mid_episode(up: Up, service: str, phase: str) -> tuple[subprocess.Popen, dict]:
    """Start ``grasp run``, kill -9 ``service`` as the executive starts ``phase``; the finished
    ``grasp run`` and the result it printed (checked to be that episode's)."""
    earlier = {ev.episode_id for ev in up.events.messages}
    run = up.run()
    started = up.events.wait_for(lambda ev: ev.phase == phase and ev.detail == "start" and ev.episode_id not in earlier,
                                 EPISODE_TIMEOUT_S)
    assert started is not None, f"the episode never reached {phase}"
    up.kill(service)
    result = finished(run)
    assert result["episode_id"] == started.episode_id
    return run, result
