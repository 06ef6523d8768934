"""Two "hosts" on one machine: ``grasp bench --attach`` on host A drives host B's stack through two routers.

Host A: a router listening on a loopback port, and the bench with one local stack
(``grasp bench --workers 1 --router A``). Host B: its own router, joined to A's listening endpoint
(``grasp serve router --listen B --connect A``), and one stack ``simB`` whose services talk only to
router B, with its own runs directory. The same episodes run in alternating pairs, in one sitting:
(a) the local stack only, (b) ``--attach``: the local stack and B's (started before, stopped
after each (b)); medians over the pairs. Episodes per minute count the episode phase
(from the executives being found to the last result; stack start-up apart). Both stacks share this
machine's cores, so (b) against (a) is the capacity one more executive adds here, not a faster
machine. Writes bench/out/attach.md (bench/results/ with UPDATE_REFERENCE=1).

    BENCH_ATTACH_OBJECTS=paper BENCH_ATTACH_POSES=4 BENCH_ATTACH_SEED=0 BENCH_ATTACH_TRIALS=3 \\
    BENCH_ATTACH_PLANNER=multi_approach .venv/bin/python bench/bench_attach.py
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from statistics import median

from zgrasp.bench.episodes import BenchDir
from zgrasp.stack import Stack, free_loopback_endpoint

from report_path import report_path, write_report  # bench/, beside this script

OUT = report_path("attach.md")
ROOT = Path(__file__).resolve().parents[1]
OBJECTS = os.environ.get("BENCH_ATTACH_OBJECTS", "paper")
POSES = int(os.environ.get("BENCH_ATTACH_POSES", "4"))
SEED = int(os.environ.get("BENCH_ATTACH_SEED", "0"))
PLANNER = os.environ.get("BENCH_ATTACH_PLANNER", "multi_approach")
TRIALS = int(os.environ.get("BENCH_ATTACH_TRIALS", "3"))   # (a), (b) pairs, alternating: the load drifts
REMOTE_ROBOT = "simB"
READY_TIMEOUT_S = 600.0
BENCH_TIMEOUT_S = 3600.0
STARTED = re.compile(r"\[bench\] \d+ episode\(s\) on (\d+) executive\(s\): (.*) \((\d+) s to start\)")


def serve_router(listen: str, connect: list[str], log: Path) -> subprocess.Popen:
    """``grasp serve router`` in its own process group (host B's router joins A with ``connect``)."""
    joins = [arg for endpoint in connect for arg in ("--connect", endpoint)]
    with open(log, "w") as sink:
        return subprocess.Popen([sys.executable, "-m", "zgrasp.cli", "serve", "router", "--listen", listen, *joins],
                                cwd=ROOT, stdout=sink, stderr=subprocess.STDOUT, start_new_session=True)


def run_bench(bench_id: str, router: str, runs_dir: Path, attach: bool) -> dict:
    """One ``grasp bench --workers 1`` on host A's router; its numbers and the machine's load."""
    cmd = [sys.executable, "-m", "zgrasp.cli", "bench", "--workers", "1", "--router", router, "--objects", OBJECTS,
           "--poses", str(POSES), "--seed", str(SEED), "--planner", PLANNER, "--bench-id", bench_id,
           "--runs-dir", str(runs_dir), "--no-report", *(["--attach"] if attach else [])]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=BENCH_TIMEOUT_S)
    sys.stderr.write(done.stderr)
    started = STARTED.search(done.stderr)
    if done.returncode != 0 or started is None:
        raise RuntimeError(f"grasp bench exited {done.returncode}: {done.stderr.strip().splitlines()[-1:]}")
    bench = BenchDir(runs_dir, bench_id)
    session = json.loads((bench.path / "sessions.jsonl").read_text().splitlines()[-1])
    results = bench.results(bench.read_manifest())
    episode_s = session["wall_s"] - int(started.group(3))
    return {"bench": bench, "robots": started.group(2), "start_s": int(started.group(3)), "episode_s": episode_s,
            "episodes": len(results), "success": sum(r.success for r in results.values()),
            "verdicts": {k: r.success for k, r in results.items()},
            "uptime": subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()}


def ran_on(bench: BenchDir, runs_dir: Path) -> int:
    """Episodes of ``bench`` whose executive wrote its own record under ``runs_dir`` (that host's)."""
    there = BenchDir(runs_dir, bench.bench_id)
    return sum(there.read_result(e) is not None for e in bench.read_manifest().episodes)


def processes_on(endpoints: list[str]) -> list[int]:
    """Live processes (not zombies) whose command line names one of ``endpoints``: every router and
    service of either host has its endpoint there."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            cmdline = (proc / "cmdline").read_bytes().decode(errors="replace").split("\0")
            state = (proc / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if state != "Z" and any(e in cmdline for e in endpoints):
            found.append(int(proc.name))
    return found


def per_min(r: dict) -> float:
    return 60.0 * r["episodes"] / r["episode_s"] if r["episode_s"] > 0 else float("nan")


def row(label: str, r: dict, remote: int) -> str:
    return (f"| {label} | {r['robots']} | {r['episodes'] - remote} / {remote} | {r['success']}/{r['episodes']} | "
            f"{r['start_s']} | {r['episode_s']:.0f} | {per_min(r):.1f} | {r['uptime'].split('load average:')[-1].strip()} |")


def trial(k: int, router_a: str, router_b: str, tmp: Path) -> tuple[dict, dict]:
    """(a) the local stack alone, then (b) ``--attach`` with host B's stack up (stopped again after)."""
    local = run_bench(f"local{k}", router_a, tmp / "host-a-runs", attach=False)
    stack_b = Stack(robot=REMOTE_ROBOT, router=router_b, start_router=False, log_dir=tmp / "logs",
                    runs_dir=tmp / "host-b-runs")
    try:
        stack_b.start(READY_TIMEOUT_S)
        both = run_bench(f"attach{k}", router_a, tmp / "host-a-runs", attach=True)
    finally:
        stack_b.stop()
    return local, both


def differing(pairs: list[tuple[dict, dict]]) -> list[str]:
    """Episode keys whose verdict differs within one of ``pairs`` of bench runs (one entry per pair)."""
    return [key for x, y in pairs for key, ok in y["verdicts"].items() if x["verdicts"].get(key) != ok]


def measure(tmp: Path, router_a: str, router_b: str) -> list[str]:
    """``TRIALS`` pairs of benches, (a) and (b) alternating, every process stopped again; the table's
    rows and the medians."""
    (tmp / "logs").mkdir()
    hub_a = Stack(robot="hostA", router=router_a, services=(), log_dir=tmp / "logs")   # host A's router alone
    hub_b = None
    pairs = []
    try:
        hub_a.start(READY_TIMEOUT_S)
        hub_b = serve_router(router_b, [router_a], tmp / "logs" / "router-b.log")
        pairs = [trial(k, router_a, router_b, tmp) for k in range(TRIALS)]
    finally:
        hub_a.stop()
        if hub_b is not None:
            hub_b.terminate()
            hub_b.wait(timeout=30)
    host_b = tmp / "host-b-runs"
    rows = [line for k, (a, b) in enumerate(pairs, 1)
            for line in (row(f"{k}: (a) local stack only", a, ran_on(a["bench"], host_b)),
                         row(f"{k}: (b) `--attach`: local + host B", b, ran_on(b["bench"], host_b)))]
    ratios = [per_min(b) / per_min(a) for a, b in pairs]
    changed = differing(pairs)
    control = differing([(pairs[0][0], a) for a, _ in pairs[1:]])
    return rows + ["", f"Median over {TRIALS} trial(s): (a) {median(per_min(a) for a, _ in pairs):.1f}, "
                       f"(b) {median(per_min(b) for _, b in pairs):.1f} episodes per minute; (b)/(a) median "
                       f"{median(ratios):.2f}x (per trial: {', '.join(f'{x:.2f}' for x in ratios)}). Verdicts that differ "
                       f"between (a) and (b) of a trial: {len(changed)} {sorted(changed)}; between trial 1's (a) and "
                       f"a later (a), the same setup again: {len(control)} {sorted(control)}."]


def main() -> int:
    routers = [free_loopback_endpoint(), free_loopback_endpoint()]
    with tempfile.TemporaryDirectory() as tmp:
        lines = measure(Path(tmp), *routers)
    left = processes_on(routers)
    text = "\n".join([
        f"Two hosts on one machine ({os.cpu_count()} cores): `{PLANNER}` on `{OBJECTS}` x {POSES} poses, seed {SEED}; "
        "host A = router + bench + one local stack, host B = its own router joined to A's + stack "
        f"`{REMOTE_ROBOT}` (its services connect to router B only)", "",
        "| run | executives | episodes local / on B | success | start-up s | episode phase s | episodes/min "
        "| load average (1, 5, 15 min) after |",
        "|---|---|---|---|---|---|---|---|", *lines,
        f"processes started by this run still alive: {len(left)}{' ' + str(left) if left else ''}", "",
        "Both hosts share these cores: (b) against (a) is the throughput one more executive adds on this "
        "machine, not a speed-up; on two machines host B brings its own cores."])
    print(text)
    write_report(OUT, f"# bench_attach\n\nCommand: `.venv/bin/python bench/bench_attach.py`\n\n{text}\n")
    return 1 if left else 0


if __name__ == "__main__":
    sys.exit(main())
