"""Closed Rerun recordings' idle CPU (``make bench``): Rerun's default batching against ours.

Every service opens one recording stream per episode (``common/recording.py``) and closes it at the
episode's end; Rerun 0.41 never drops a stream made from Python, so each closed one keeps a
batcher thread that wakes every flush tick. Here ``STREAMS`` streams are opened, logged to, flushed
and closed as a service does over that many episodes, in one child process per configuration
(Rerun's default tick, and ``batcher_config()``'s), the two children in turn ``ROUNDS`` times; the
figure is the child's CPU time over ``IDLE_S`` seconds of sleep afterwards, per second (the
median of the rounds). Prints markdown and writes ``bench/out/recording.md`` (``bench/results/``
with UPDATE_REFERENCE=1).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from report_path import report_path, write_report  # noqa: E402  (bench/, beside this script)

STREAMS = int(os.environ.get("BENCH_RECORDING_STREAMS", "100"))
ROUNDS = int(os.environ.get("BENCH_RECORDING_ROUNDS", "3"))
IDLE_S = 3.0
CONFIGS = ("rerun_default", "zgrasp")

CHILD = """
import sys, time
import rerun as rr
from zgrasp.common.recording import batcher_config, close_recording
config = rr.ChunkBatcherConfig.DEFAULT() if sys.argv[1] == "rerun_default" else batcher_config()
for k in range(int(sys.argv[2])):
    rec = rr.RecordingStream("zgrasp", recording_id=f"bench-{k}", batcher_config=config)
    rec.set_sinks(rr.FileSink(f"{sys.argv[3]}/{k}.rrd"))
    rec.log("points", rr.Points3D([[0.0, 0.0, float(k)]]))
    close_recording(rec)
start = time.process_time()
time.sleep(float(sys.argv[4]))
print((time.process_time() - start) / float(sys.argv[4]) * 1e3)
"""


def idle_cpu_ms_per_s(config: str, folder: str) -> float:
    """CPU (ms per s) of a child that has closed ``STREAMS`` recordings made with ``config``."""
    out = subprocess.run([sys.executable, "-c", CHILD, config, str(STREAMS), folder, str(IDLE_S)],
                         capture_output=True, text=True, check=True, cwd=ROOT)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    figures = {name: [] for name in CONFIGS}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(ROUNDS):
            for name in CONFIGS:
                folder = Path(tmp) / name
                folder.mkdir(exist_ok=True)
                figures[name].append(idle_cpu_ms_per_s(name, str(folder)))
    median = {name: float(np.median(v)) for name, v in figures.items()}
    lines = ["# Closed recordings' idle CPU", "",
             f"{STREAMS} recording streams opened, logged to and closed (one service over {STREAMS} episodes), "
             f"then {IDLE_S:.0f} s of sleep; CPU per second of it, median of {ROUNDS} alternating rounds. "
             "Command: `.venv/bin/python bench/bench_recording.py`.", "",
             "| batching | idle CPU (ms per s) | per closed stream (us per s) |", "|---|---:|---:|"]
    for name in CONFIGS:
        lines.append(f"| {name} | {median[name]:.2f} | {median[name] / STREAMS * 1e3:.1f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    write_report(report_path("recording.md"), text)


if __name__ == "__main__":
    main()
