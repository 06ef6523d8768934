"""Latency from cloud publication to plan reply over Zenoh (640x480), beside the planner's own time.

Starts a router and a real planner service process on loopback, publishes sample clouds on
``…/camera/cloud`` and asks ``…/planner/plan`` for each by ``seq``. Prints a markdown table and
writes bench/out/zenoh.md (bench/results/ with UPDATE_REFERENCE=1).
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np

from common.keys import Keys
from common.messages import GraspPlan, NextView, NoGrasp, PointCloud
from common.transport import open_router, open_session, publisher, request, wait_alive
from services.planner.sample import sample_cloud
from zgrasp.stack import free_loopback_endpoint

from report_path import report_path  # bench/, beside this script

ROUNDS = 40
OUT = report_path("zenoh.md")


def main() -> int:
    endpoint = free_loopback_endpoint()
    router = open_router(endpoint)
    planner = subprocess.Popen([sys.executable, "-m", "zgrasp.cli", "serve", "planner", "--router", endpoint,
                                "--robot", "bench0", "--log-level", "WARNING"])
    session = open_session(endpoint)
    keys = Keys("bench0")
    try:
        if wait_alive(session, [keys.alive("planner")], 60.0):
            raise SystemExit("planner service did not start")
        publish = publisher(session, keys.camera_cloud, bulky=True)
        time.sleep(0.5)  # let the publisher match the planner's subscriber
        points, T = sample_cloud(seed=0)
        latency, planner_ms = [], []
        for seq in range(1, ROUNDS + 1):
            t0 = time.perf_counter()
            publish(PointCloud(points=points, T_world_sensor=T.tolist(), stamp=time.time(), seq=seq))
            reply = request(session, keys.planner_plan, PointCloud(points=np.zeros((0, 3), np.float32), seq=seq),
                            (GraspPlan, NextView, NoGrasp), timeout_s=30.0)
            latency.append((time.perf_counter() - t0) * 1e3)
            planner_ms.append(reply.timing_ms.get("total", float("nan")))
        lat, own = np.array(latency[5:]), np.array(planner_ms[5:])
        table = "\n".join([
            f"Cloud publication -> plan reply over Zenoh, 640x480 sample cloud ({points.nbytes / 1e6:.1f} MB), "
            f"{len(lat)} rounds after 5 warm-up",
            "",
            "| | p50 ms | p90 ms |",
            "|---|---|---|",
            f"| end to end (publish + query + plan + reply) | {np.median(lat):.1f} | {np.percentile(lat, 90):.1f} |",
            f"| planner's own time (timing_ms.total) | {np.median(own):.1f} | {np.percentile(own, 90):.1f} |",
            f"| transport overhead (end to end - planner) | {np.median(lat - own):.1f} | {np.percentile(lat - own, 90):.1f} |",
            "",
            f"ratio end-to-end / planner (medians): {np.median(lat) / np.median(own):.2f}",
        ])
        print(table)
        OUT.parent.mkdir(parents=True, exist_ok=True)
        OUT.write_text(f"# bench_zenoh\n\nCommand: `.venv/bin/python bench/bench_zenoh.py`\n\n{table}\n")
    finally:
        planner.terminate()
        planner.wait(10)
        session.close()
        router.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
