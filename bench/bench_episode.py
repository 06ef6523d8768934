"""Episode wall time per phase and CPU per episode per process: a real stack on loopback, a few library objects x seeds.

Prints a markdown table (p50 / p90 seconds per phase, the time outside the phases, and the CPU
seconds each of the stack's processes spent per episode, start-up excluded, read from ``/proc``)
and writes bench/out/episode.md (bench/results/ with UPDATE_REFERENCE=1).
The full evaluation (success rates, baselines, failure taxonomy, episodes per minute per core) is `grasp bench`.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from zgrasp.common.messages import EpisodeRequest
from zgrasp.episode import run_episode
from zgrasp.stack import Stack, free_loopback_endpoint

from report_path import report_path, write_report  # bench/, beside this script

OBJECTS = ("water_bottle", "box", "mug", "flat_box", "spray_bottle")
SEEDS = (0, 1)
OUT = report_path("episode.md")


def process_cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process and of its children it has waited for (``/proc/<pid>/stat``)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return sum(int(f) for f in fields[11:15]) / os.sysconf("SC_CLK_TCK")  # utime, stime, cutime, cstime


def stack_cpu_s(stack: Stack) -> dict[str, float]:
    return {name: process_cpu_s(proc.pid) for name, proc in stack.processes.items()}


def main() -> int:
    phases: dict[str, list[float]] = defaultdict(list)
    walls, outside, successes = [], [], 0
    with tempfile.TemporaryDirectory() as runs:
        t0 = time.perf_counter()
        with Stack(robot="benchep", router=free_loopback_endpoint(), runs_dir=Path(runs)) as stack:
            startup = time.perf_counter() - t0
            cpu_before = stack_cpu_s(stack)
            for obj in OBJECTS:
                for seed in SEEDS:
                    r = run_episode(EpisodeRequest(object=obj, seed=seed, runs_dir=runs), stack.robot, stack.router)
                    successes += r.success
                    walls.append(r.wall_time_s)
                    outside.append(r.wall_time_s - sum(r.phase_times_s.values()))
                    for phase, seconds in r.phase_times_s.items():
                        phases[phase].append(seconds)
            cpu = {name: s - cpu_before[name] for name, s in stack_cpu_s(stack).items()}
    n = len(walls)
    rows = [f"| {p} | {np.median(v):.3f} | {np.percentile(v, 90):.3f} |" for p, v in phases.items()]
    cpu_rows = [f"| {name} | {seconds / n:.3f} |" for name, seconds in sorted(cpu.items(), key=lambda kv: -kv[1])]
    table = "\n".join([
        f"{n} episodes ({', '.join(OBJECTS)} x seeds {list(SEEDS)}), {successes} held; stack start-up {startup:.1f} s; "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores",
        "", "| phase | p50 s | p90 s |", "|---|---:|---:|", *rows,
        f"| outside the phases (recording begin and end, merge, ground truth) | {np.median(outside):.3f} | "
        f"{np.percentile(outside, 90):.3f} |",
        f"| **episode wall time** | **{np.median(walls):.2f}** | **{np.percentile(walls, 90):.2f}** |",
        "", "| process | CPU s per episode (start-up excluded) |", "|---|---:|", *cpu_rows,
        f"| **all** | **{sum(cpu.values()) / n:.3f}** |",
    ])
    print(table)
    write_report(OUT, f"# bench_episode\n\nCommand: `.venv/bin/python bench/bench_episode.py`\n\n{table}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
