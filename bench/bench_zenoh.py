"""Latency of a 640x480 cloud over Zenoh, shared memory beside the network path, in one run.

Starts a router and, per path, a real planner service process and an echo process (this script
with ``--echo``: decodes each cloud and acknowledges its ``seq``). The shared-memory path is
Zenoh's default on one host; the network path turns shared memory off in every session of it
(``transport/shared_memory/enabled: false``), as a subscriber on another machine would see it.
A third path is the shared-memory one with an episode recording open, as in every ``grasp run``
episode: its planner logs each plan to Rerun (after the reply, ``ServiceRuntime.log_after_reply``).
Each round runs every path once, in a shuffled order, so load on the machine (and the recorded
planner's logging after its reply) hits all alike. Prints a markdown table and writes
bench/out/zenoh.md (bench/results/ with UPDATE_REFERENCE=1).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from zgrasp.common.keys import Keys
from zgrasp.common.messages import EpisodeEvent, FrameRequest, GraspPlan, NextView, NoGrasp, PointCloud, wire_copy
from zgrasp.common.transport import (
    ZENOH_CONFIG_ENV,
    open_router,
    open_session,
    publisher,
    request,
    serve,
    subscribe,
    wait_alive,
)
from zgrasp.services.planner.sample import sample_cloud
from zgrasp.stack import free_loopback_endpoint

from report_path import report_path, write_report  # bench/, beside this script

ROUNDS = 40
WARM_UP = 5
OUT = report_path("zenoh.md")
NO_SHM = "{transport: {shared_memory: {enabled: false}}}"
PATHS = ("shared memory", "network", "shared memory, episode recorded")
START_S = 120.0
PLAN_TIMEOUT_S = 60.0


def echo_keys(robot: str) -> tuple[str, str, str]:
    """(clouds to the echo process, its acknowledgements, its small queryable): apart from the planner's keys."""
    prefix = f"{Keys(robot).prefix}/bench"
    return f"{prefix}/cloud", f"{prefix}/ack", f"{prefix}/ping"


def echo(robot: str, router: str) -> int:
    """Decode every cloud on the robot's cloud key and acknowledge its seq (a small message); answer
    small queries with their request."""
    session = open_session(router)
    cloud_key, ack_key, ping_key = echo_keys(robot)
    ack = publisher(session, ack_key)
    subscribe(session, cloud_key, PointCloud, lambda cloud: ack(FrameRequest(seq=cloud.seq)))
    serve(session, ping_key, FrameRequest, lambda req: req, "echo")
    token = session.liveliness().declare_token(f"{Keys(robot).prefix}/alive/echo")
    threading.Event().wait()
    token.undeclare()
    return 0


class BenchPath:
    """One path: its robot id, publishing session, planner and echo processes; with ``runs_dir`` the
    planner records an episode there while the rounds run."""

    def __init__(self, name: str, router: str, robot: str, config: str | None, runs_dir: Path | None = None):
        self.name, self.robot, self.runs_dir = name, robot, runs_dir
        env = {**os.environ, **({ZENOH_CONFIG_ENV: config} if config else {})}
        recording = ["--runs-dir", str(runs_dir)] if runs_dir else []
        self.procs = [
            subprocess.Popen([sys.executable, "-m", "zgrasp.cli", "serve", "planner", "--router", router,
                              "--robot", robot, "--log-level", "WARNING", *recording], env=env),
            subprocess.Popen([sys.executable, __file__, "--echo", robot, router], env=env),
        ]
        self.session = open_session(router, config_file=config)
        self.keys = Keys(robot)
        cloud_key, ack_key, self.ping_key = echo_keys(robot)
        self.publish = publisher(self.session, self.keys.camera_cloud, bulky=True)
        self.publish_echo = publisher(self.session, cloud_key, bulky=True)
        self._acked = threading.Condition()
        self._acks: set[int] = set()
        self._sub = subscribe(self.session, ack_key, FrameRequest, self._on_ack)
        self.one_way_ms: list[float] = []
        self.ping_ms: list[float] = []
        self.end_to_end_ms: list[float] = []
        self.planner_ms: list[float] = []

    def _on_ack(self, msg: FrameRequest) -> None:
        with self._acked:
            self._acks.add(msg.seq)
            self._acked.notify_all()

    def wait_ready(self) -> None:
        missing = wait_alive(self.session, [self.keys.alive("planner"), f"{self.keys.prefix}/alive/echo"], START_S)
        if missing:
            raise SystemExit(f"{self.name}: not started: {missing}")
        deadline = time.monotonic() + START_S
        while not (self.publish.publisher.matching_status.matching and self.publish_echo.publisher.matching_status.matching):
            if time.monotonic() > deadline:
                raise SystemExit(f"{self.name}: the planner / echo subscriptions never matched")
            time.sleep(0.1)
        if self.runs_dir:
            self._begin_episode()

    def _begin_episode(self) -> None:
        """An executive's ``begin``: the planner opens its part of the episode recording."""
        events = publisher(self.session, self.keys.executive_events)
        deadline = time.monotonic() + START_S
        while not events.publisher.matching_status.matching:
            if time.monotonic() > deadline:
                raise SystemExit(f"{self.name}: the planner does not follow the episode events")
            time.sleep(0.1)
        events(EpisodeEvent(episode_id="bench", phase="begin", recording_id="bench-zenoh", runs_subdir="bench",
                            start_wall_s=time.time()))
        if wait_alive(self.session, [self.keys.recording("planner")], START_S):
            raise SystemExit(f"{self.name}: the planner opened no recording")

    def round(self, cloud: PointCloud) -> None:
        """One cloud to the echo process (transport and decoding alone), one to the planner, then a
        small query to the echo process (idle as long as the planner ran: the round trip's floor)."""
        t0 = time.perf_counter()
        self.publish_echo(cloud)
        with self._acked:
            if not self._acked.wait_for(lambda: cloud.seq in self._acks, timeout=PLAN_TIMEOUT_S):
                raise SystemExit(f"{self.name}: cloud {cloud.seq} not acknowledged")
        self.one_way_ms.append((time.perf_counter() - t0) * 1e3)
        t0 = time.perf_counter()
        self.publish(cloud)
        reply = request(self.session, self.keys.planner_plan, PointCloud(points=np.zeros((0, 3), np.float32), seq=cloud.seq),
                        (GraspPlan, NextView, NoGrasp), timeout_s=PLAN_TIMEOUT_S)
        self.end_to_end_ms.append((time.perf_counter() - t0) * 1e3)
        self.planner_ms.append(reply.timing_ms.get("total", float("nan")))
        t0 = time.perf_counter()
        request(self.session, self.ping_key, FrameRequest(seq=cloud.seq), FrameRequest, timeout_s=PLAN_TIMEOUT_S)
        self.ping_ms.append((time.perf_counter() - t0) * 1e3)

    def close(self) -> None:
        for p in self.procs:
            p.terminate()
            p.wait(10)
        self.session.close()


def _row(label: str, values: list[float]) -> str:
    v = np.array(values[WARM_UP:])
    return f"| {label} | {np.median(v):.1f} | {np.percentile(v, 90):.1f} |"


def table(paths: list[BenchPath], nbytes: int) -> str:
    lines = [f"640x480 sample cloud ({nbytes / 1e6:.1f} MB), {ROUNDS - WARM_UP} rounds per path after {WARM_UP} "
             f"warm-up, each round in a shuffled order; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores", "",
             "| | p50 ms | p90 ms |", "|---|---|---|"]
    for p in paths:
        e2e, own = np.array(p.end_to_end_ms), np.array(p.planner_ms)
        lines += [_row(f"{p.name}: cloud publication -> decoded in another process (+ small ack)", p.one_way_ms),
                  _row(f"{p.name}: cloud publication -> plan reply", p.end_to_end_ms),
                  _row(f"{p.name}: planner's own time (timing_ms.total)", p.planner_ms),
                  _row(f"{p.name}: transport share (end to end - planner)", list(e2e - own)),
                  _row(f"{p.name}: small query round trip to the idle echo process", p.ping_ms)]
    lines.append("")
    for p in paths:
        lines.append(f"{p.name}: end to end / planner (medians) = "
                     f"{np.median(p.end_to_end_ms[WARM_UP:]) / np.median(p.planner_ms[WARM_UP:]):.2f}")
    return "\n".join(lines)


def main() -> int:
    endpoint = free_loopback_endpoint()
    router = open_router(endpoint)
    with tempfile.TemporaryDirectory() as tmp:
        no_shm = Path(tmp) / "no-shm.json5"
        no_shm.write_text(NO_SHM)
        paths = [BenchPath(PATHS[0], endpoint, "bench0", None), BenchPath(PATHS[1], endpoint, "bench1", str(no_shm)),
                 BenchPath(PATHS[2], endpoint, "bench2", None, runs_dir=Path(tmp) / "runs")]
        try:
            for p in paths:
                p.wait_ready()
            sampled, T = sample_cloud(seed=0)
            points = wire_copy(sampled)   # as the camera publishes it (services/camera/depth.py)
            order = np.random.default_rng(0)
            for seq in range(1, ROUNDS + 1):
                for i in order.permutation(len(paths)):
                    paths[i].round(PointCloud(points=points, T_world_sensor=T.tolist(), stamp=time.time(), seq=seq))
            text = table(paths, points.nbytes)
        finally:
            for p in paths:
                p.close()
            router.close()
    print(text)
    write_report(OUT, f"# bench_zenoh\n\nCommand: `.venv/bin/python bench/bench_zenoh.py`\n\n{text}\n")
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--echo":
        sys.exit(echo(sys.argv[2], sys.argv[3]))
    sys.exit(main())
