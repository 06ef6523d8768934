"""Episode wall time per phase: a real stack on loopback, a few library objects x seeds.

Prints a markdown table (p50 / p90 seconds per phase) and writes bench/out/episode.md (bench/results/ with
UPDATE_REFERENCE=1).
The full evaluation (success rates, baselines, failure taxonomy) is `grasp bench`.
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from zgrasp.common.messages import EpisodeRequest
from zgrasp.episode import run_episode
from zgrasp.stack import Stack, free_loopback_endpoint

from report_path import report_path  # bench/, beside this script

OBJECTS = ("water_bottle", "box", "mug", "flat_box", "spray_bottle")
SEEDS = (0, 1)
OUT = report_path("episode.md")


def main() -> int:
    phases: dict[str, list[float]] = defaultdict(list)
    walls, successes = [], 0
    with tempfile.TemporaryDirectory() as runs:
        t0 = time.perf_counter()
        with Stack(robot="benchep", router=free_loopback_endpoint(), runs_dir=Path(runs)) as stack:
            startup = time.perf_counter() - t0
            for obj in OBJECTS:
                for seed in SEEDS:
                    r = run_episode(EpisodeRequest(object=obj, seed=seed, runs_dir=runs), stack.robot, stack.router)
                    successes += r.success
                    walls.append(r.wall_time_s)
                    for phase, seconds in r.phase_times_s.items():
                        phases[phase].append(seconds)
    n = len(walls)
    rows = [f"| {p} | {np.median(v):.3f} | {np.percentile(v, 90):.3f} |" for p, v in phases.items()]
    table = "\n".join([
        f"{n} episodes ({', '.join(OBJECTS)} x seeds {list(SEEDS)}), {successes} held; stack start-up {startup:.1f} s",
        "", "| phase | p50 s | p90 s |", "|---|---:|---:|", *rows,
        f"| **episode wall time** | **{np.median(walls):.2f}** | **{np.percentile(walls, 90):.2f}** |",
    ])
    print(table)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(f"# bench_episode\n\nCommand: `.venv/bin/python bench/bench_episode.py`\n\n{table}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
