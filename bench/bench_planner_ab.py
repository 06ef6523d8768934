"""A planner change side by side (``make bench``): the planner of a git revision against this working tree.

On a shared 2-core machine two runs of ``bench_planner.py`` minutes apart differ by 10% or more,
which hides most single changes. Here the revision (``--rev``, default ``HEAD``, unpacked with
``git archive``) and the working tree each run in a worker process of their own, and the two are
asked in turn to plan the same cloud, so at any moment only one of them computes and both see the
same machine: per cloud, ``--runs`` plans each, alternating which goes first, after a warm-up of
each; a cloud's time is the least of its runs. The clouds are ``bench_planner.py``'s (the bench's
24 ray-cast clouds and ``HELDOUT`` procedural held-out first views). The report gives per cloud set
both medians, the median of the per-cloud ratios (working tree / revision: the figure to quote; the
p50s of a few dozen clouds of two or three sizes jump between the sizes) and the ratio of the summed
times, and how many clouds got the same plan from both (ranked TCP poses to the last bit), so a
speed-up that changes plans is seen as one.

    .venv/bin/python bench/bench_planner_ab.py                 # HEAD against the uncommitted change
    .venv/bin/python bench/bench_planner_ab.py --rev a52ba36 --planner force_balance

Prints markdown and writes it to ``bench/out/planner_ab.md`` (``bench/results/`` with UPDATE_REFERENCE=1).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tarfile
import tempfile
from io import BytesIO
from pathlib import Path

from zgrasp.cli import apply_process_env_defaults  # imports no numpy: numpy comes after it

apply_process_env_defaults()   # one OpenBLAS thread, as every grasp process: steady timings

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench_planner import HELDOUT, clouds_for_timing, clouds_heldout  # noqa: E402  (bench/, beside this script)

from report_path import report_path, write_report  # noqa: E402

RESULTS = report_path("planner_ab.md")
TREE_PARTS = ("zgrasp", "common", "services", "config")   # what a worker imports and reads

# A worker: plans cloud k of the .npz on request ("k" on stdin), answers "ms fingerprint" on stdout.
WORKER = """
import hashlib, sys, time
import numpy as np
from zgrasp.services.planner.params import load_planner_params
from zgrasp.services.planner.registry import PLANNERS
clouds = np.load(sys.argv[1])
plan, params = PLANNERS[sys.argv[2]], load_planner_params()
for line in sys.stdin:
    k = int(line)
    points, T = clouds[f"points_{k}"], clouds[f"T_{k}"]
    t0 = time.perf_counter()
    result = plan(points, T, params, 0, 0)
    ms = (time.perf_counter() - t0) * 1e3
    digest = hashlib.sha1(result.kind.encode())
    for g in result.ranked_grasps:
        digest.update(np.ascontiguousarray(g.T_world_tcp).tobytes())
    print(f"{ms:.4f} {digest.hexdigest()}", flush=True)
"""


def unpack_revision(rev: str, into: Path) -> Path:
    """The revision's importable tree (``TREE_PARTS``) under ``into`` (links kept, as in a checkout)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev, *TREE_PARTS],
                             check=True, capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(archive)) as tar:
        tar.extractall(into, filter="tar")
    return into


class Worker:
    """One planner process over a tree; :meth:`plan` asks it for one cloud."""

    def __init__(self, tree: Path, clouds_npz: Path, planner: str):
        env = dict(os.environ, PYTHONPATH=str(tree))
        self.proc = subprocess.Popen([sys.executable, "-c", WORKER, str(clouds_npz), planner], cwd=tree, env=env,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def plan(self, k: int) -> tuple[float, str]:
        self.proc.stdin.write(f"{k}\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the planner worker ended (exit code {self.proc.wait()})")
        ms, digest = line.split()
        return float(ms), digest

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


def compare(workers: dict[str, Worker], indices: list[int], runs: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Per cloud the least time of each side over ``runs`` alternating plans, and how many clouds
    got the same plan from both."""
    best = {side: [] for side in workers}
    same = 0
    for k in indices:
        digests = {side: w.plan(k)[1] for side, w in workers.items()}          # warm-up, and the plans
        same += len(set(digests.values())) == 1
        times = {side: [] for side in workers}
        for r in range(runs):
            for side in (list(workers) if r % 2 == 0 else list(workers)[::-1]):
                times[side].append(workers[side].plan(k)[0])
        for side in workers:
            best[side].append(min(times[side]))
    old, new = (np.array(best[side]) for side in workers)
    return old, new, same


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rev", default="HEAD", help="the git revision to compare against (default HEAD)")
    ap.add_argument("--planner", default="multi_approach")
    ap.add_argument("--runs", type=int, default=4, help="plans per cloud and side after the warm-up")
    args = ap.parse_args()
    sets = {"bench's clouds": clouds_for_timing()}
    if HELDOUT:
        sets["held-out clouds"] = clouds_heldout(HELDOUT)
    with tempfile.TemporaryDirectory(prefix="zgrasp-ab-") as tmp:
        tmp = Path(tmp)
        flat = [(name, points, T) for clouds in sets.values() for name, points, T in clouds]
        np.savez(tmp / "clouds.npz", **{f"points_{k}": p for k, (_, p, _) in enumerate(flat)},
                 **{f"T_{k}": T for k, (_, _, T) in enumerate(flat)})
        tree = unpack_revision(args.rev, tmp / "rev")
        workers = {args.rev: Worker(tree, tmp / "clouds.npz", args.planner),
                   "working tree": Worker(ROOT, tmp / "clouds.npz", args.planner)}
        lines = [f"# Planner A/B: `{args.planner}` at `{args.rev}` against the working tree", "",
                 f"Command: `.venv/bin/python bench/bench_planner_ab.py --rev {args.rev} --planner {args.planner} "
                 f"--runs {args.runs}`; load average {os.getloadavg()[0]:.1f} at start, {os.cpu_count()} cores.", "",
                 f"| clouds | n | p50 `{args.rev}` (ms) | p50 working tree (ms) | median per-cloud ratio | ratio of "
                 "the sums | same plans |", "|---|---:|---:|---:|---:|---:|---:|"]
        start = 0
        try:
            for label, clouds in sets.items():
                indices = list(range(start, start + len(clouds)))
                start += len(clouds)
                old, new, same = compare(workers, indices, args.runs)
                lines.append(f"| {label} | {len(clouds)} | {np.median(old):.2f} | {np.median(new):.2f} | "
                             f"**{np.median(new / old):.3f}** | {new.sum() / old.sum():.3f} | {same}/{len(clouds)} |")
        finally:
            for w in workers.values():
                w.close()
    report = "\n".join(lines) + "\n"
    print(report)
    write_report(RESULTS, report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
