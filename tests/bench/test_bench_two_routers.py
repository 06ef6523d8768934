"""Two "hosts" on loopback, each with its own Zenoh router: router B joins router A's listening
endpoint (``grasp serve router --connect``), a stack talks only to router B, and ``grasp bench
--attach`` on router A runs its episodes there."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from zgrasp.bench.episodes import BenchDir
from zgrasp.common.keys import Keys
from zgrasp.common.transport import open_session, wait_alive, wait_gone
from zgrasp.stack import Stack, free_loopback_endpoint

ROOT = Path(__file__).resolve().parents[2]
ROUTE_TIMEOUT_S = 30.0   # router B retries A with back-off; a bound, not a pause
GONE_TIMEOUT_S = 30.0


def serve_router(listen: str, *connect: str) -> subprocess.Popen:
    joins = [arg for endpoint in connect for arg in ("--connect", endpoint)]
    return subprocess.Popen([sys.executable, "-m", "zgrasp.cli", "serve", "router", "--listen", listen, *joins],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def stop(proc: subprocess.Popen) -> None:
    proc.terminate()
    proc.wait(timeout=30)


def test_bench_on_router_a_runs_on_an_executive_behind_router_b(tmp_path):
    router_a, router_b = free_loopback_endpoint(), free_loopback_endpoint()
    robot = f"hostb{os.getpid()}"
    host_b_runs = tmp_path / "host-b-runs"   # host B's own runs directory
    with Stack(robot=robot, router=router_a, services=(), log_dir=tmp_path / "logs"):   # host A: its router only
        hub_b = serve_router(router_b, router_a)
        try:
            with Stack(robot=robot, router=router_b, start_router=False, log_dir=tmp_path / "logs",
                       runs_dir=host_b_runs):
                cmd = [sys.executable, "-m", "zgrasp.cli", "bench", "--attach", "--router", router_a, "--workers", "0",
                       "--objects", "box", "--poses", "1", "--planner", "centroid", "--bench-id", "two",
                       "--runs-dir", str(tmp_path / "host-a-runs")]
                done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
        finally:
            stop(hub_b)
        assert done.returncode == 0, done.stdout + done.stderr
        assert f"on 1 executive(s): {robot}" in done.stderr
        bench = BenchDir(tmp_path / "host-a-runs", "two")
        (episode,) = bench.read_manifest().episodes
        assert bench.read_result(episode) is not None   # written on A from the reply
        assert BenchDir(host_b_runs, "two").read_result(episode) is not None   # the executive ran on B


def test_services_behind_router_b_are_seen_from_a_only_through_b(tmp_path):
    router_a, router_b = free_loopback_endpoint(), free_loopback_endpoint()
    robot = f"via{os.getpid()}"
    hub_b = serve_router(router_b, router_a)   # B first: it keeps trying A until A listens
    try:
        with (Stack(robot=robot, router=router_b, start_router=False, services=("planner",), log_dir=tmp_path),
              Stack(robot=robot, router=router_a, services=(), log_dir=tmp_path)):
            session = open_session(router_a)
            try:
                alive = Keys(robot).alive("planner")
                assert wait_alive(session, [alive], timeout_s=ROUTE_TIMEOUT_S) == [], "the planner is not seen from A"
                stop(hub_b)
                assert wait_gone(session, [alive], timeout_s=GONE_TIMEOUT_S) == []
            finally:
                session.close()
    finally:
        if hub_b.poll() is None:
            stop(hub_b)


def test_a_bad_connect_endpoint_is_one_line():
    out = subprocess.run([sys.executable, "-m", "zgrasp.cli", "serve", "router", "--listen", free_loopback_endpoint(),
                          "--connect", "127.0.0.1:7447"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1 and "tcp/HOST:PORT" in out.stderr, out.stderr
