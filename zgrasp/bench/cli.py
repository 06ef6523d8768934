"""``grasp bench``: success rate, views and latency over objects x seeded poses, against baselines.

    grasp bench --objects paper --poses 20 --seed 0 --workers 2 --planner force_balance,centroid
    grasp bench --bench-id 20260101-120000          # resume an interrupted bench (same episodes)
    grasp bench --attach --router tcp/10.0.0.5:7447 # use every live executive on that router
    grasp bench --report ID1,ID2                    # one report over several benches
    grasp bench --objects procedural:heldout:200    # the procedural family's held-out split (or :train:N)
    grasp bench --objects path/to/meshes/           # every mesh file there (registered by content hash)
    grasp bench --offline --objects procedural:heldout:200 --planner force_balance   # planner only, no physics

Episodes are planners x objects x poses; pose seeds derive from ``--seed``, the object and the
pose index only, so every planner and every bench with the same seed gets the same episodes.
Everything lives under ``<runs-dir>/bench-<id>/`` (manifest, one directory per episode with its
``result.json`` and ``episode.rrd``, logs, ``report.md``). Rerunning with the same ``--bench-id``
runs only the episodes without a result. Exit status: 0 when every episode has a result, 1 when
some are left (rerun to resume), 2 on bad arguments, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import json
import shlex
import signal
import sys
import time
from pathlib import Path

from zgrasp.bench.cameras import CAMERAS
from zgrasp.bench.episodes import (
    BenchDir,
    Manifest,
    atomic_write,
    check_episode_counts,
    make_episodes,
    new_bench_id,
    resolve_objects,
)
from zgrasp.bench.report import write_report
from zgrasp.bench.runner import Coordinator, Progress, Reaper, live_robots, start_stacks, stop_stacks
from zgrasp.common.transport import router_endpoint
from zgrasp.services.planner.registry import DEFAULT_PLANNER, PLANNERS, planner_names
from zgrasp.stack import free_loopback_endpoint

DEFAULTS = {"objects": "paper", "poses": 20, "seed": 0, "planner": DEFAULT_PLANNER, "max_views": 2, "cameras": "survey"}


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="grasp bench", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--objects", help="'paper' (the paper's six), 'all' (the library), procedural:train:N, "
                                      "procedural:heldout:N, household:train:N, household:heldout:N, a mesh file or "
                                      "directory, or a,b,... (default: paper)")
    ap.add_argument("--poses", type=int, help="seeded random poses per object (default: 20)")
    ap.add_argument("--seed", type=int, help="bench seed: the pose seeds derive from it (default: 0)")
    ap.add_argument("--planner", help=f"planner(s), comma-separated: {', '.join(PLANNERS)} (default: {DEFAULT_PLANNER})")
    ap.add_argument("--max-views", type=int, help="planner views per episode (default: 2, the paper's limit)")
    ap.add_argument("--cameras", choices=CAMERAS, help="survey: the executive's survey view (default); random: a "
                                                       "seeded random survey view of the wrist camera per episode, "
                                                       "on the arm's side of the table (zgrasp/bench/cameras.py)")
    ap.add_argument("--workers", type=int, default=None,
                    help="stacks to start on this machine, sim0..sim{K-1} on one router (default: 2, or 0 with --attach)")
    ap.add_argument("--attach", action="store_true", help="also use every live executive found on the router")
    ap.add_argument("--router", default=None, help="router endpoint (default: a free loopback port for --workers; "
                                                   "$ZGRASP_ROUTER or tcp/127.0.0.1:7447 with --attach)")
    ap.add_argument("--robot-prefix", default="sim", help="robot id prefix of the stacks started here")
    ap.add_argument("--bench-id", default=None, help="bench directory name (default: a timestamp); reuse to resume")
    ap.add_argument("--runs-dir", default="runs")
    ap.add_argument("--episode-timeout-s", type=float, default=300.0)
    ap.add_argument("--no-report", action="store_true", help="do not write report.md at the end")
    ap.add_argument("--report", metavar="ID[,ID...]", help="only write the report of these benches (combined)")
    ap.add_argument("--with-offline", metavar="ID[,ID...]", default=None,
                    help="add these planner-only evaluations (runs/offline-ID, from --offline) to the report")
    ap.add_argument("--out", default=None, help="with --report: where to write it (default: the first bench's directory, "
                                                "or runs/report-ID1+ID2 for several)")
    return ap


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def build_manifest(args: argparse.Namespace, bench_id: str) -> Manifest:
    from zgrasp.services.sim.objects import object_names

    v = {k: getattr(args, k) if getattr(args, k) is not None else d for k, d in DEFAULTS.items()}
    planners = planner_names(v["planner"])
    check_episode_counts(v["poses"], v["max_views"])
    objects = resolve_objects(v["objects"], object_names())
    return Manifest(bench_id=bench_id, planners=planners, objects=objects, poses=v["poses"], seed=v["seed"],
                    max_views=v["max_views"], episodes=make_episodes(planners, objects, v["poses"], v["seed"]),
                    created=time.strftime("%Y-%m-%dT%H:%M:%S%z"), commands=[], cameras=v["cameras"])


def open_bench(args: argparse.Namespace, command: str) -> tuple[BenchDir, Manifest]:
    bench_id = args.bench_id or new_bench_id()
    bench = BenchDir(args.runs_dir, bench_id)
    wanted = build_manifest(args, bench_id)
    if bench.exists():
        manifest = bench.read_manifest()
        explicit = any(getattr(args, k) is not None for k in DEFAULTS)
        if explicit and not manifest.same_episodes(wanted):
            raise ValueError(f"bench {bench_id} exists with other episodes ({', '.join(manifest.planners)} x "
                             f"{len(manifest.objects)} objects x {manifest.poses} poses, seed {manifest.seed}); "
                             f"give no episode flags to resume it, or a new --bench-id")
    else:
        manifest = wanted
    if command not in (manifest.commands or []):
        manifest.commands = [*(manifest.commands or []), command]
    bench.write_manifest(manifest)
    return bench, manifest


class Session:
    """This run's line in ``sessions.jsonl`` (rewritten after each episode, so a killed run keeps its time)."""

    def __init__(self, bench: BenchDir, command: str, executives: int):
        self.path = bench.path / "sessions.jsonl"
        self.before = self.path.read_text().splitlines() if self.path.exists() else []
        self.start = time.time()
        self.record = {"command": command, "start": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(self.start)),
                       "executives": executives, "episodes_run": 0, "wall_s": 0.0}
        self.save()

    def save(self, ran: int | None = None) -> None:
        if ran is not None:
            self.record["episodes_run"] = ran
        self.record["wall_s"] = round(time.time() - self.start, 2)
        atomic_write(self.path, "\n".join([*self.before, json.dumps(self.record)]) + "\n")


def offline_dirs(args: argparse.Namespace) -> list[Path]:
    """``--with-offline`` ids as their directories; ValueError for one without a summary."""
    dirs = [Path(args.runs_dir) / f"offline-{i.strip()}" for i in (args.with_offline or "").split(",") if i.strip()]
    missing = [str(d) for d in dirs if not (d / "summary.json").exists()]
    if missing:
        raise ValueError(f"no planner-only evaluation summary in {', '.join(missing)} (run grasp bench --offline --id ID)")
    return dirs


def _interrupt(*_):
    raise KeyboardInterrupt


def run_bench(args: argparse.Namespace, command: str) -> int:
    bench, manifest = open_bench(args, command)
    pending = bench.pending(manifest)
    total = len(manifest.episodes)
    _say(f"[bench] bench-{manifest.bench_id}: {total} episodes ({', '.join(manifest.planners)} x {len(manifest.objects)} "
         f"objects x {manifest.poses} poses), {total - len(pending)} already done; directory {bench.path}")
    if pending:
        workers = args.workers if args.workers is not None else (0 if args.attach else 2)
        router = args.router or (router_endpoint() if args.attach else free_loopback_endpoint())
        start = time.time()
        session = Session(bench, command, 0)
        session.record["router"] = router
        session.save()
        stacks = []
        reaper = Reaper() if workers > 0 else None
        try:
            if workers > 0:
                _say(f"[bench] starting {workers} stack(s) on {router} (logs: {bench.path / 'logs'})")
                stacks = start_stacks(workers, router, bench.path / "logs", args.robot_prefix, say=_say, reaper=reaper,
                                      runs_dir=Path(args.runs_dir))
            robots = [s.robot for s in stacks]
            session.record["pids"] = [proc.pid for s in stacks for proc in s.processes.values()]
            session.save()
            if args.attach:
                robots += [r for r in live_robots(router) if r not in robots]
            if not robots:
                _say(f"[bench] no executive to run episodes on {router} (start stacks with --workers K or `grasp up`)")
                return 1
            _say(f"[bench] {len(pending)} episode(s) on {len(robots)} executive(s): {', '.join(robots)}"
                 f" ({time.time() - start:.0f} s to start)")
            session.record["executives"] = len(robots)
            session.record["robots"] = robots
            progress = Progress(total=total, done=total - len(pending),
                                success=sum(r.success for r in bench.results(manifest).values()), workers=len(robots))
            ran = [0]

            def on_result(_result) -> None:
                ran[0] += 1
                session.save(ran[0])

            progress.on_result = on_result
            coordinator = Coordinator(bench, manifest, router, robots, progress, args.episode_timeout_s, say=_say,
                                      attach=args.attach)
            left = coordinator.run()
        except KeyboardInterrupt:
            _say(f"\n[bench] interrupted: rerun `grasp bench --bench-id {manifest.bench_id} --runs-dir {args.runs_dir}` "
                 f"to resume")
            return 130
        except (RuntimeError, TimeoutError) as e:
            _say(f"[bench] {e}")
            return 1
        finally:
            session.save()
            stop_stacks(stacks)
            if reaper is not None:
                reaper.close()
        if left:
            _say(f"[bench] {len(left)} episode(s) not run (no executive left: {coordinator.retired}); rerun to resume")
    left = bench.pending(manifest)
    if not args.no_report:
        report, summary = write_report([bench], offline_dirs=offline_dirs(args))
        for p, s in summary["planners"].items():
            print(f"{p}: {s['success']}/{s['episodes']} held ({100 * s['success_rate']:.1f}%), "
                  f"mean views {s['mean_views']:.2f}, planning median {s['planning_ms_median'] or 0:.1f} ms, "
                  f"episode median {s['wall_s_median'] or 0:.2f} s")
        print(f"report: {report}")
    return 1 if left else 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--offline" in argv:   # the planner-only evaluator (zgrasp/bench/offline.py): no stacks, no physics
        from zgrasp.bench import offline

        return offline.main([a for a in argv if a != "--offline"])
    args = parser().parse_args(argv)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        offline_dirs(args)   # checked before any episode runs
    except ValueError as e:
        _say(f"grasp bench: {e}")
        return 2
    if args.report:
        benches = [BenchDir(args.runs_dir, i.strip()) for i in args.report.split(",") if i.strip()]
        missing = [b.path for b in benches if not b.exists()]
        if missing or not benches:
            _say(f"grasp bench: no bench manifest in {', '.join(map(str, missing)) or '(none given)'}")
            return 2
        out = Path(args.out) if args.out else (None if len(benches) == 1 else
                                               Path(args.runs_dir) / ("report-" + "+".join(b.bench_id for b in benches)))
        report, _ = write_report(benches, out, offline_dirs(args))
        print(f"report: {report}")
        return 0
    try:
        return run_bench(args, "grasp bench " + shlex.join(argv))
    except ValueError as e:
        _say(f"grasp bench: {e}")
        return 2
