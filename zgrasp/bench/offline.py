"""Planner-only evaluation (no physics): ray-cast wrist-camera clouds of true meshes, plan, and judge
each grasp on the true mesh.

    python -m zgrasp.bench.offline --objects procedural:heldout:200 --planner force_balance,centroid,min_width
    grasp bench --offline --objects procedural:train:100 --poses 2 --planner force_balance --id tune-1

For each object x seeded pose (the sim's own seeded placement, ``zgrasp.services.sim.objects.
seeded_object_pose``, resting on the table top at world z = 0), the cloud is ray-cast from the
executive's survey view (``config/executive.toml``) with the sim camera's intrinsics and noise model
(``config/sim.toml``: 640x480, 60 degree HFOV, Kinect-like noise; ``zgrasp.bench.raycast``), and
handed to the planner by name (``zgrasp.services.planner.registry.PLANNERS``). A grasp is judged on the
true mesh (``zgrasp.bench.grasp_check``: the open hand above the table and clear of the object along
the approach and at the grasp, two-contact force closure with mu <= ``mu_max``). A next view is
ray-cast from the pose the planner asks for (reachability is not checked here) and planned again
with ``view_index`` 1. An episode succeeds when the first grasp it gets, within ``max_views``
views, is sound. The same object x pose gives every planner the same clouds. With ``--cameras
random`` each episode's camera is drawn from its seed instead (``zgrasp.bench.cameras``: another
sensor, another pose about the object, 0.35-0.9 m away and 25-85 degrees up, clouds organised or
not): the planner away from the one view it was tuned from.

Output: ``<runs-dir>/offline-<id>/`` with ``episodes.jsonl`` (one line per planner x object x pose),
``summary.json`` and ``report.md`` (success, first-view success, how often some grasp of the ranked
list is sound, per-category and per-object tables, failure taxonomy, planning time, and where the
first sound grasp sits in the ranked lists and how well each score part tells sound grasps from
unsound ones: ``zgrasp.bench.ranking``). At most 2
worker processes. ``--planner-set name=value`` overrides planner parameters (tune on the train split).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
import time
import zlib
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import trimesh
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, PositiveInt

from zgrasp.bench.cameras import CAMERAS, Camera, RandomCameraParams, delivered, random_camera
from zgrasp.bench.episodes import (
    atomic_write,
    episode_seed,
    new_bench_id,
    resolve_objects,
)
from zgrasp.bench.force_closure import PAD_GRID
from zgrasp.bench.grasp_check import SOUND, VERDICTS, TrueObject, score_grasp
from zgrasp.bench.ranking import first_sound_ranks, part_separations
from zgrasp.common.config import parse_override

MAX_WORKERS = 2
MAX_OBJECT_ROWS = 40    # the report lists objects one by one up to this many


class OfflineParams(BaseModel):
    """The evaluator's own numbers (the camera, table, placement and hand come from the services' configs)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    mu_max: PositiveFloat = Field(0.4, description="a sound grasp needs at most this friction coefficient")
    surface_samples: PositiveInt = Field(20000, description="points sampled on the true surface for the hand's overlap test")
    table_z_m: float = Field(0.0, description="world height of the table top (the sim's world z = 0)")
    pad_rays: int = Field(
        PAD_GRID, ge=3, description="the judge's rays per pad side (pad_rays x pad_rays over each pad's face; an odd "
                                    "count puts one on the centre). 9 rays put 2.75 mm between rays across a 22 mm pad, "
                                    "wider than the 2 mm contact band on a tilted face: at a corner the patch can be "
                                    "one ray and one face's normal (README: the judge's resolution)")


# --- the world of one episode -------------------------------------------------------------------

class Evaluator:
    """Everything one worker needs, loaded once: the services' parameters and the planners."""

    def __init__(self, overrides: list[str] | None = None, planner_overrides: list[str] | None = None,
                 cameras: str = "survey"):
        from zgrasp.common.gripper import load_gripper_spec
        from zgrasp.services.executive.params import load_executive_params
        from zgrasp.services.planner.params import load_planner_params
        from zgrasp.services.planner.registry import PLANNERS
        from zgrasp.services.sim.params import load_sim_params

        self.params = OfflineParams(**dict(parse_override(o) for o in overrides or []))
        self.sim = load_sim_params()
        self.executive = load_executive_params()
        self.planner_params = load_planner_params(overrides=list(planner_overrides or []))
        self.gripper = load_gripper_spec()
        self.planners = PLANNERS
        if cameras not in CAMERAS:
            raise ValueError(f"cameras must be one of {', '.join(CAMERAS)}, not {cameras!r}")
        self.cameras = cameras
        self.random_cameras = RandomCameraParams()

    def survey_pose(self) -> np.ndarray:
        return self.executive.survey_view()

    def table_meshes(self) -> list[trimesh.Trimesh]:
        s, top = self.sim, self.params.table_z_m
        table = trimesh.creation.box((s.table_size_x_m, s.table_size_y_m, s.table_thickness_m))
        table.apply_translation([s.table_center_x_m, s.table_center_y_m, top - s.table_thickness_m / 2])
        floor = trimesh.creation.box((2 * s.floor_half_size_m, 2 * s.floor_half_size_m, 0.02))
        floor.apply_translation([0.0, 0.0, top - s.table_height_m - 0.01])   # the sim's floor, under the table
        return [table, floor]

    def place(self, name: str, seed: int) -> tuple[object, np.ndarray, trimesh.Trimesh]:
        """The object's spec, its true pose (resting on the table top) and its world mesh."""
        from zgrasp.services.sim.objects import get_object, seeded_object_pose

        spec = get_object(name, self.sim)
        T = seeded_object_pose(spec, seed, self.sim)
        T[2, 3] = self.params.table_z_m
        mesh = spec.visual_mesh()
        world = mesh.copy()
        world.apply_transform(T)
        return spec, T, world

    def camera(self, T_object: np.ndarray, seed: int) -> Camera | None:
        """The episode's random camera (``zgrasp.bench.cameras``), or None for the survey view."""
        return random_camera(self.random_cameras, T_object[:3, 3], seed) if self.cameras == "random" else None

    def first_pose(self, camera: Camera | None) -> np.ndarray:
        return self.survey_pose() if camera is None else camera.T_world_sensor

    def cloud(self, scene: list[trimesh.Trimesh], T_world_sensor: np.ndarray, seed: int, view: int,
              camera: Camera | None = None):
        """The view's ray-cast cloud with the sim camera's noise: the sim's sensor, or ``camera``'s
        (its intrinsics, and its clouds delivered as it delivers them)."""
        from zgrasp.bench.raycast import render_sim_like

        noise_seed = zlib.crc32(f"offline:{seed}:{view}".encode())
        if camera is None:
            return render_sim_like(scene, T_world_sensor, self.sim, noise_seed)
        sensor = self.sim.model_copy(update={"camera_width_px": camera.width_px, "camera_height_px": camera.height_px,
                                             "camera_hfov_deg": camera.hfov_deg})
        points, T = render_sim_like(scene, T_world_sensor, sensor, noise_seed)
        return delivered(points, camera.unorganised, noise_seed), T


def evaluate_pose(ev: Evaluator, name: str, pose_index: int, seed: int, planners: list[str], max_views: int) -> list[dict]:
    """Every planner on one object x pose (shared clouds): one record per planner."""
    spec, T_obj, world_mesh = ev.place(name, seed)
    truth = TrueObject.from_mesh(spec.visual_mesh(), T_obj, ev.params.surface_samples, seed=seed & 0xFFFF)
    scene = [*ev.table_meshes(), world_mesh]
    camera = ev.camera(T_obj, seed)
    first = ev.cloud(scene, ev.first_pose(camera), seed, 0, camera)
    shoot = lambda T, view: ev.cloud(scene, T, seed, view, camera)  # noqa: E731
    params = ev.planner_params.model_copy(update={"max_views": max_views})
    records = []
    for planner in planners:
        rec = {"planner": planner, "object": name, "category": spec.category, "pose_index": pose_index, "seed": seed}
        if camera is not None:
            rec["camera"] = {"eye_m": camera.T_world_sensor[:3, 3].round(4).tolist(), "width_px": camera.width_px,
                             "height_px": camera.height_px, "hfov_deg": camera.hfov_deg, "unorganised": camera.unorganised}
        rec.update(_episode(ev, ev.planners[planner], params, first, shoot, truth, max_views))
        records.append(rec)
    return records


def _episode(ev: Evaluator, plan_fn, params, first_cloud, shoot, truth: TrueObject, max_views: int) -> dict:
    """Plan from the first view and, when asked, from the next (``shoot(T_world_sensor, view)``: its
    cloud); judge the first grasp."""
    points, T_sensor = first_cloud
    views, plan_ms = [], []
    for view in range(max_views):
        t0 = time.perf_counter()
        result = plan_fn(points, T_sensor, params, view, 0)
        plan_ms.append((time.perf_counter() - t0) * 1e3)
        views.append({"kind": result.kind, "reason": result.reason, "failed_step": result.failed_step})
        if result.kind == "grasp":
            scores = [_judge(ev, g, truth) for g in result.ranked_grasps]
            g, score = result.ranked_grasps[0], scores[0]
            rec = _record(score.verdict, score.detail, views, plan_ms, score.mu_needed, g.T_world_tcp, g.opening_m)
            rec["ranked_sound"] = [s.sound for s in scores]
            rec["ranked_score_parts"] = [{k: round(float(v), 4) for k, v in ranked.score_parts.items()}
                                         for ranked in result.ranked_grasps]
            return rec
        if result.kind != "next_view" or view + 1 >= max_views:
            break
        T_sensor = np.asarray(result.next_view.T_world_sensor, float)
        points, T_sensor = shoot(T_sensor, view + 1)
    last = views[-1]
    if last["kind"] == "next_view":
        return _record("asked for a view beyond the limit", last["reason"], views, plan_ms)
    step = last["failed_step"] or "?"
    return _record(f"no grasp (step {step})", last["reason"], views, plan_ms)


def _judge(ev: Evaluator, g, truth: TrueObject):
    return score_grasp(g.T_world_tcp, g.opening_m, truth, ev.params.table_z_m, ev.gripper,
                       ev.executive.pregrasp_offset_m, ev.params.mu_max, pad_rays=ev.params.pad_rays)


def _record(verdict: str, detail: str, views: list[dict], plan_ms: list[float], mu: float | None = None,
            T_world_tcp: np.ndarray | None = None, opening_m: float | None = None) -> dict:
    return {"success": verdict == SOUND, "first_view_success": verdict == SOUND and len(views) == 1,
            "verdict": verdict, "detail": detail, "views": len(views), "view_kinds": [v["kind"] for v in views],
            "view_reasons": [v["reason"] for v in views],
            "mu_needed": mu, "plan_ms": [round(t, 3) for t in plan_ms], "ranked_sound": [], "ranked_score_parts": [],
            "grasp": None if T_world_tcp is None else {"T_world_tcp": np.asarray(T_world_tcp).tolist(), "opening": opening_m}}


# --- workers --------------------------------------------------------------------------------------

_WORKER: Evaluator | None = None


def _init_worker(overrides: list[str], planner_overrides: list[str], cameras: str) -> None:
    global _WORKER
    _WORKER = Evaluator(overrides, planner_overrides, cameras)


def _run_task(task: tuple) -> list[dict]:
    name, pose_index, seed, planners, max_views = task
    try:
        return evaluate_pose(_WORKER, name, pose_index, seed, planners, max_views)
    except Exception as e:  # noqa: BLE001  (one bad object must not end the evaluation)
        line = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"[:300]
        return [{"planner": p, "object": name, "category": "?", "pose_index": pose_index, "seed": seed,
                 **_record("evaluator error", line, [], [])} for p in planners]


def run(objects: list[str], planners: list[str], poses: int, bench_seed: int, max_views: int, workers: int,
        overrides: list[str] | None = None, on_record=None, planner_overrides: list[str] | None = None,
        cameras: str = "survey") -> list[dict]:
    """All planners x objects x poses; records in task order (pose-major), whatever the workers."""
    tasks = [(o, i, episode_seed(bench_seed, o, i), planners, max_views) for i in range(poses) for o in objects]
    records: list[dict] = []
    workers = max(1, min(workers, MAX_WORKERS, len(tasks)))
    if workers == 1:
        _init_worker(overrides or [], planner_overrides or [], cameras)
        results = map(_run_task, tasks)
        return _collect(results, records, on_record)
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(workers, initializer=_init_worker, initargs=(overrides or [], planner_overrides or [], cameras)) as pool:
        return _collect(pool.imap(_run_task, tasks), records, on_record)


def _collect(results, records: list[dict], on_record) -> list[dict]:
    for batch in results:
        for rec in batch:
            records.append(rec)
            if on_record:
                on_record(rec)
    return records


# --- summary and report ---------------------------------------------------------------------------

def summarize(records: list[dict]) -> dict:
    """Per planner: success, first-view success, mean views, planning ms, per-category success, taxonomy."""
    by_planner: dict[str, list[dict]] = defaultdict(list)
    for r in records:
        by_planner[r["planner"]].append(r)
    out = {}
    for planner, recs in by_planner.items():
        ms = [t for r in recs for t in r["plan_ms"]]
        cats: dict[str, list[bool]] = defaultdict(list)
        objs: dict[str, list[bool]] = defaultdict(list)
        for r in recs:
            cats[r["category"]].append(r["success"])
            objs[r["object"]].append(r["success"])
        out[planner] = {
            "episodes": len(recs), "success": sum(r["success"] for r in recs),
            "success_rate": _rate(sum(r["success"] for r in recs), len(recs)),
            "first_view_success_rate": _rate(sum(r["first_view_success"] for r in recs), len(recs)),
            "ranked_any_sound_rate": _rate(sum(any(r.get("ranked_sound", [])) for r in recs), len(recs)),
            "mean_views": float(np.mean([r["views"] for r in recs])) if recs else 0.0,
            "planning_ms_median": float(np.median(ms)) if ms else None,
            "planning_ms_p90": float(np.percentile(ms, 90)) if ms else None,
            "categories": {c: {"episodes": len(v), "success": sum(v), "success_rate": _rate(sum(v), len(v))}
                           for c, v in sorted(cats.items())},
            "objects": {o: {"episodes": len(v), "success": sum(v)} for o, v in objs.items()},
            "failures": dict(Counter(r["verdict"] for r in recs if not r["success"]).most_common()),
            "first_sound_rank": {str(k): v for k, v in sorted(first_sound_ranks(recs).items())},
            "score_part_separation": part_separations(recs),
        }
    return out


def _rate(k: int, n: int) -> float:
    return k / n if n else 0.0


def report_markdown(summary: dict, meta: dict) -> str:
    """The report: what was run, then :func:`offline_tables`."""
    lines = [f"# Planner-only evaluation {meta['id']}", "", f"`{meta['command']}`", "", describe_run(meta), ""]
    return "\n".join(lines + offline_tables(summary, "##")) + "\n"


def describe_run(meta: dict) -> str:
    where = ("a seeded random camera per episode (zgrasp/bench/cameras.py: sensor, orbit pose, organised or not)"
             if meta.get("cameras") == "random" else "the executive's survey view")
    return (f"{meta['objects']} objects x {meta['poses']} pose(s), seed {meta['seed']}, max {meta['max_views']} views; "
            f"ray-cast clouds with the sim camera's noise from {where}, grasps judged on the true "
            f"mesh (hand above the table, clear of the object on the approach and at the grasp, force closure "
            f"mu <= {meta['mu_max']:g}). Next views are not checked for reachability.")


def offline_tables(summary: dict, heading: str) -> list[str]:
    """Headline per planner, success per category and object, the failure taxonomy and the ranked
    grasps (:func:`ranking_tables`) (markdown lines)."""
    planners = list(summary)
    lines = ["| planner | episodes | success | first-view success | some ranked grasp sound | mean views "
             "| planning ms p50 | p90 |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for p, s in summary.items():
        lines.append(f"| {p} | {s['episodes']} | {100 * s['success_rate']:.1f}% | {100 * s['first_view_success_rate']:.1f}% "
                     f"| {100 * s.get('ranked_any_sound_rate', 0.0):.1f}% | {s['mean_views']:.2f} "
                     f"| {_ms(s['planning_ms_median'])} | {_ms(s['planning_ms_p90'])} |")
    lines += ["", f"{heading} Success per category", "", "| category | episodes | " + " | ".join(planners) + " |",
              "|---|---:|" + "---:|" * len(planners)]
    for c in sorted({c for s in summary.values() for c in s["categories"]}):
        cells = [summary[p]["categories"].get(c) for p in planners]
        n = next((x["episodes"] for x in cells if x), 0)
        lines.append(f"| {c} | {n} | " + " | ".join(f"{100 * x['success_rate']:.0f}%" if x else "-" for x in cells) + " |")
    objects = list(dict.fromkeys(o for s in summary.values() for o in s.get("objects", {})))
    if len(objects) <= MAX_OBJECT_ROWS:
        lines += ["", f"{heading} Success per object", "", "| object | " + " | ".join(planners) + " |",
                  "|---|" + "---:|" * len(planners)]
        for o in objects:
            cells = [summary[p].get("objects", {}).get(o) for p in planners]
            lines.append(f"| {o} | " + " | ".join(f"{x['success']}/{x['episodes']}" if x else "-" for x in cells) + " |")
    lines += ["", f"{heading} Failure taxonomy (episodes)", "", "| outcome | " + " | ".join(planners) + " |",
              "|---|" + "---:|" * len(planners)]
    outcomes = [v for v in VERDICTS if v != SOUND]
    outcomes += sorted({f for s in summary.values() for f in s["failures"]} - set(outcomes))
    for o in outcomes:
        counts = [summary[p]["failures"].get(o, 0) for p in planners]
        if any(counts):
            lines.append(f"| {o} | " + " | ".join(str(c) for c in counts) + " |")
    return lines + [""] + ranking_tables(summary, heading)


def ranking_tables(summary: dict, heading: str) -> list[str]:
    """Where the first sound grasp sits in the ranked lists, and how well each score part tells the
    sound ranked grasps from the unsound ones (``zgrasp.bench.ranking``), per planner with parts."""
    planners = [p for p, s in summary.items() if any(v is not None for v in s.get("score_part_separation", {}).values())]
    if not planners:
        return []
    ranks = sorted({int(k) for p in planners for k in summary[p]["first_sound_rank"]} - {0})
    lines = [f"{heading} Ranked grasps", "", "Episodes by the rank of the first sound grasp of their ranked list "
             "(the first is the one judged; none: no sound grasp in the list):", "",
             "| planner | " + " | ".join(str(k) for k in ranks) + " | none |", "|---|" + "---:|" * (len(ranks) + 1)]
    for p in planners:
        counts = summary[p]["first_sound_rank"]
        lines.append(f"| {p} | " + " | ".join(str(counts.get(str(k), 0)) for k in [*ranks, 0]) + " |")
    parts = list(dict.fromkeys(k for p in planners for k in summary[p]["score_part_separation"]))
    lines += ["", "How each score part tells sound ranked grasps from unsound ones: the chance that a sound one "
              "costs less than an unsound one (0.5: chance, 1: a perfect order):", "",
              "| score part | " + " | ".join(planners) + " |", "|---|" + "---:|" * len(planners)]
    for part in parts:
        cells = [summary[p]["score_part_separation"].get(part) for p in planners]
        lines.append(f"| {part} | " + " | ".join("-" if c is None else f"{c:.2f}" for c in cells) + " |")
    return lines + [""]


def _ms(v: float | None) -> str:
    return "-" if v is None else f"{v:.1f}"


# --- command line ---------------------------------------------------------------------------------

def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="grasp bench --offline", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--objects", default="procedural:heldout:200",
                    help="paper, all, procedural:train:N, procedural:heldout:N[:START], household:train:N, "
                         "household:heldout:N[:START], names, mesh files or a directory")
    ap.add_argument("--planner", default=None,
                    help="planner name(s) of the planner registry, comma-separated (default: the registry's default)")
    ap.add_argument("--poses", type=int, default=1, help="seeded poses per object (default 1)")
    ap.add_argument("--seed", type=int, default=0, help="bench seed: pose seeds derive from it and the object")
    ap.add_argument("--max-views", type=int, default=2)
    ap.add_argument("--cameras", choices=CAMERAS, default="survey",
                    help="survey: the executive's survey view (default); random: a seeded random camera per episode "
                         "(sensor, pose about the object, organised or unorganised clouds)")
    ap.add_argument("--workers", type=int, default=MAX_WORKERS, help=f"worker processes (at most {MAX_WORKERS})")
    ap.add_argument("--id", default=None, help="output directory name offline-<id> (default: a timestamp)")
    ap.add_argument("--runs-dir", default="runs")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE",
                    help="evaluator parameter override (mu_max, surface_samples, pad_rays, ...)")
    ap.add_argument("--planner-set", dest="planner_overrides", action="append", default=[], metavar="NAME=VALUE",
                    help="planner parameter override (config/planner.toml names), for tuning on the train split")
    return ap


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser().parse_args(argv)
    try:
        from zgrasp.bench.episodes import check_episode_counts
        from zgrasp.services.planner.params import load_planner_params
        from zgrasp.services.planner.registry import DEFAULT_PLANNER, planner_names

        planners = planner_names(args.planner or DEFAULT_PLANNER)
        check_episode_counts(args.poses, args.max_views)
        from zgrasp.services.sim.objects import object_names

        objects = resolve_objects(args.objects, object_names())
        OfflineParams(**dict(parse_override(o) for o in args.overrides))
        load_planner_params(overrides=args.planner_overrides)
    except ValueError as e:
        print(f"grasp bench --offline: {e}", file=sys.stderr)
        return 2
    run_id = args.id or new_bench_id()
    out = Path(args.runs_dir) / f"offline-{run_id}"
    out.mkdir(parents=True, exist_ok=True)
    command = "python -m zgrasp.bench.offline " + " ".join(argv)
    return write_outputs(out, run_id, command, args, objects, planners)


def write_outputs(out: Path, run_id: str, command: str, args, objects: list[str], planners: list[str]) -> int:
    total = len(objects) * args.poses
    log = (out / "episodes.jsonl").open("w")
    done = [0]

    def on_record(rec: dict) -> None:
        log.write(json.dumps(rec) + "\n")
        log.flush()
        done[0] += 1
        if done[0] % (10 * len(planners)) == 0:
            print(f"[offline] {done[0] // len(planners)}/{total} object poses", file=sys.stderr, flush=True)

    t0 = time.time()
    with log:
        records = run(objects, planners, args.poses, args.seed, args.max_views, args.workers, args.overrides, on_record,
                      args.planner_overrides, args.cameras)
    summary = summarize(records)
    meta = {"id": run_id, "command": command, "objects": len(objects), "poses": args.poses, "seed": args.seed,
            "max_views": args.max_views, "mu_max": OfflineParams(**dict(parse_override(o) for o in args.overrides)).mu_max,
            "wall_s": round(time.time() - t0, 1), "workers": min(args.workers, MAX_WORKERS), "cameras": args.cameras}
    atomic_write(out / "summary.json", json.dumps({"meta": meta, "planners": summary}, indent=1))
    atomic_write(out / "report.md", report_markdown(summary, meta))
    for p, s in summary.items():
        print(f"{p}: {s['success']}/{s['episodes']} sound ({100 * s['success_rate']:.1f}%), first view "
              f"{100 * s['first_view_success_rate']:.1f}%, planning median {_ms(s['planning_ms_median'])} ms")
    print(f"report: {out / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
