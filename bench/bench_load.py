"""The planner under a camera's load: 640x480 clouds at 30 Hz for 60 s, each planned by ``seq``.

Starts a router and a real planner service process on loopback. A clock publishes a cloud on
``…/camera/cloud`` every 1/rate s and, without waiting for earlier answers, asks ``…/planner/plan``
for it (a few client threads); latency runs from the publication to the reply. With ``--inline``
each query carries its cloud instead (no ``camera/cloud`` publication). The planner's
resident memory is read from ``/proc`` at the start (after warm-up), every second and at the end.
Replies that are errors (``busy`` when the planner's workers and backlog are full, ``no_reply``)
are counted by code. Prints a markdown table and writes bench/out/load.md or load-inline.md (untracked;
bench/results/ with UPDATE_REFERENCE=1).

    .venv/bin/python bench/bench_load.py [--rate-hz 30] [--duration-s 60] [--inline]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import threading
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from zgrasp.common.keys import Keys
from zgrasp.common.messages import PointCloud, plan_reply_types
from zgrasp.common.transport import RemoteError, open_router, open_session, publisher, request, wait_alive
from zgrasp.services.planner.sample import sample_cloud
from zgrasp.stack import free_loopback_endpoint

from report_path import report_path, write_report  # bench/, beside this script

WARMUP_CLOUDS = 10
CLIENT_THREADS = 8          # queries in flight from the bench at most (the rest wait their turn here)
REPLY_TIMEOUT_S = 10.0
SAMPLE_SEEDS = 4            # distinct clouds, cycled


def rss_mib(pid: int, field: str = "VmRSS") -> float:
    """Resident memory of a process from ``/proc/<pid>/status`` (MiB); ``VmHWM`` is its peak."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no {field} for process {pid}")


class Load:
    """Publish-and-plan at a fixed rate; latencies and error codes of every round."""

    def __init__(self, session, keys: Keys, clouds: list[tuple[np.ndarray, np.ndarray]], inline: bool):
        self.session, self.keys, self.inline = session, keys, inline
        self.clouds = [PointCloud(points=points, T_world_sensor=T.tolist(), stamp=time.time()) for points, T in clouds]
        self.publish = publisher(session, keys.camera_cloud, bulky=True)
        self.latency_ms: list[float] = []
        self.planner_ms: list[float] = []
        self.codes: Counter = Counter()
        self.examples: dict[str, str] = {}  # the first message of each error code
        self._lock = threading.Lock()

    def cloud(self, seq: int) -> PointCloud:
        return self.clouds[seq % len(self.clouds)].model_copy(update={"seq": seq, "stamp": time.time()})

    def publish_cloud(self, seq: int) -> float:
        """Publish cloud ``seq`` (unless queries carry their clouds); the time it went out."""
        t0 = time.perf_counter()
        if not self.inline:
            self.publish(self.cloud(seq))
        return t0

    def plan(self, seq: int, t0: float) -> None:
        try:
            query = self.cloud(seq) if self.inline else PointCloud(points=np.zeros((0, 3), np.float32), seq=seq)
            reply = request(self.session, self.keys.planner_plan, query,
                            tuple(plan_reply_types().values()), timeout_s=REPLY_TIMEOUT_S)
            code, own_ms = "ok", reply.timing_ms.get("total", float("nan"))
        except RemoteError as e:
            code, own_ms = e.code, None
            self.examples.setdefault(code, e.message)
        with self._lock:
            self.codes[code] += 1
            if own_ms is not None:
                self.latency_ms.append((time.perf_counter() - t0) * 1e3)
                self.planner_ms.append(own_ms)


def warm_up(load: Load) -> None:
    """Rounds one at a time until :data:`WARMUP_CLOUDS` were planned (the first may find the planner
    not yet subscribed to the clouds)."""
    for seq in range(1, 3 * WARMUP_CLOUDS):
        load.plan(seq, load.publish_cloud(seq))
        if load.codes["ok"] >= WARMUP_CLOUDS:
            return
    raise SystemExit(f"the planner planned {load.codes['ok']} of the warm-up clouds: {dict(load.codes)}")


def drive(load: Load, rate_hz: float, duration_s: float, first_seq: int, on_second) -> int:
    """Run rounds on a fixed clock (no drift: each round is due at start + k/rate); returns the count."""
    rounds = int(rate_hz * duration_s)
    start = time.perf_counter()
    with ThreadPoolExecutor(CLIENT_THREADS) as pool:
        for k in range(rounds):
            due = start + k / rate_hz
            time.sleep(max(0.0, due - time.perf_counter()))
            seq = first_seq + k
            pool.submit(load.plan, seq, load.publish_cloud(seq))
            if k % int(rate_hz) == 0:
                on_second()
    return rounds


def table(args, load: Load, rounds: int, rss: dict[str, float], lag_s: float) -> str:
    lat, own = np.array(load.latency_ms), np.array(load.planner_ms)
    errors = ", ".join(f"{code} {n}" for code, n in sorted(load.codes.items()) if code != "ok") or "none"
    return "\n".join([
        f"Planner under load: {rounds} clouds 640x480 at {args.rate_hz:g} Hz for {args.duration_s:g} s, "
        f"{SAMPLE_SEEDS} distinct clouds cycled, {CLIENT_THREADS} client threads, "
        + ("each query carrying its cloud" if args.inline else "published on camera/cloud, planned by seq"),
        "",
        "| measure | value |",
        "|---|---:|",
        f"| replies: plans / errors | {load.codes['ok']} / {rounds - load.codes['ok']} ({errors}) |",
        f"| latency publication -> plan, p50 / p99 / max ms | {np.median(lat):.1f} / {np.percentile(lat, 99):.1f} / "
        f"{lat.max():.1f} |",
        f"| planner's own time (timing_ms.total) p50 / p99 ms | {np.median(own):.1f} / {np.percentile(own, 99):.1f} |",
        f"| planner RSS start (after warm-up) / end MiB | {rss['start']:.0f} / {rss['end']:.0f} |",
        f"| planner RSS growth MiB (end - start) / max seen during the run | {rss['end'] - rss['start']:+.0f} / "
        f"{rss['max']:.0f} |",
        f"| planner peak RSS (VmHWM) MiB | {rss['peak']:.0f} |",
        f"| bench clock behind schedule at the end s | {lag_s:.2f} |",
        "",
        *(f"- first `{code}`: {message}" for code, message in sorted(load.examples.items())),
    ])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate-hz", type=float, default=30.0)
    parser.add_argument("--duration-s", type=float, default=60.0)
    parser.add_argument("--inline", action="store_true", help="send each cloud in its query instead of by seq")
    args = parser.parse_args(argv)
    endpoint = free_loopback_endpoint()
    router = open_router(endpoint)
    planner = subprocess.Popen([sys.executable, "-m", "zgrasp.cli", "serve", "planner", "--router", endpoint,
                                "--robot", "load0", "--log-level", "WARNING"])
    session = open_session(endpoint)
    keys = Keys("load0")
    try:
        if wait_alive(session, [keys.alive("planner")], 60.0):
            raise SystemExit("planner service did not start")
        load = Load(session, keys, [sample_cloud(seed) for seed in range(SAMPLE_SEEDS)], args.inline)
        warm_up(load)
        for kept in (load.latency_ms, load.planner_ms, load.codes, load.examples):
            kept.clear()
        rss = {"start": rss_mib(planner.pid)}
        rss["max"] = rss["start"]
        started = time.perf_counter()
        rounds = drive(load, args.rate_hz, args.duration_s, 3 * WARMUP_CLOUDS,
                       lambda: rss.update(max=max(rss["max"], rss_mib(planner.pid))))
        lag_s = time.perf_counter() - started - args.duration_s
        rss.update(end=rss_mib(planner.pid), peak=rss_mib(planner.pid, "VmHWM"))
        text = table(args, load, rounds, rss, lag_s)
        print(text)
        out = report_path("load-inline.md" if args.inline else "load.md")
        write_report(out, f"# bench_load\n\nCommand: `.venv/bin/python bench/bench_load.py --rate-hz {args.rate_hz:g} "
                     f"--duration-s {args.duration_s:g}{' --inline' if args.inline else ''}`\n\n{text}\n")
    finally:
        planner.terminate()
        planner.wait(10)
        session.close()
        router.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
