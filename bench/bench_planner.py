"""Planner benchmark (``make bench``): time per step on 640x480 clouds, and a Table-I-style table.

Clouds are ray-cast by the tests' scene generator (``tests/planner/scenes.py``) with Kinect-like
noise. Each cloud is planned ``RUNS`` times after one warm-up by every planner of ``PLANNERS``
(the default ``multi_approach`` with its top-k, and the paper's ``force_balance``), interleaved
run by run so that both see the same machine load; per-step p50/p90 are over all plans. The floor
is one vectorised pass over the same cloud (``np.isfinite`` on every point plus the rigid
transform of every point to the world), the least any planner must spend on it; the ratio is
planner p50 / floor p50. Parameters: ``config/planner.toml`` (the service's). The Table-I-style
table gives the paper's two balance values (XOY angle in rad, |Z1 - Z2| in mm) of the paper's
planner for our versions of the paper's objects, beside the paper's. The same timing runs again on
``HELDOUT`` first-view clouds of the procedural held-out family (``proc-heldout-NNNN``, ray-cast as
``zgrasp.bench.offline`` does from the executive's survey view), where the harder shapes cost more.
Last, ``grasp plan CLOUD --json`` is run ``CLI_RUNS`` times as a user runs it (a fresh process each):
its wall time beside the planning time it reports, the difference being start-up and imports.

Prints markdown and writes it to ``bench/out/planner.md`` (``bench/results/`` with UPDATE_REFERENCE=1).
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from zgrasp.cli import apply_process_env_defaults  # imports no numpy: numpy comes after it

apply_process_env_defaults()   # one OpenBLAS thread, as every grasp process: steady timings

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.planner import scenes as S  # noqa: E402
from zgrasp.services.planner.params import PlannerParams, load_planner_params  # noqa: E402
from zgrasp.services.planner.pipeline import STEPS, plan  # noqa: E402
from zgrasp.services.planner.registry import PLANNERS as REGISTRY  # noqa: E402

from report_path import report_path, write_report  # noqa: E402  (bench/, beside this script)

RUNS = int(os.environ.get("BENCH_PLANNER_RUNS", "20"))
HELDOUT = int(os.environ.get("BENCH_PLANNER_HELDOUT", "16"))   # procedural held-out clouds (0: none)
CLI_RUNS = int(os.environ.get("BENCH_PLANNER_CLI_RUNS", "7"))    # fresh `grasp plan` processes (0: none)
PLANNERS = ("multi_approach", "force_balance")
TABLE = 0.75
RESULTS = report_path("planner.md")

# (name, mesh factory, look-at height above the table) for the timing set
TIMING_OBJECTS = [
    ("box 60x50x150", lambda: S.box((0.06, 0.05, 0.15)), 0.075),
    ("cylinder d70", lambda: S.cylinder(0.035, 0.15), 0.075),
    ("cup with handle", S.ikea_cup, 0.05),
    ("spray bottle", S.spray_bottle, 0.12),
    ("sport water bottle", S.sport_water_bottle, 0.12),
    ("beer bottle", S.beer_bottle, 0.11),
    ("mayonnaise jar", S.mayonnaise_jar, 0.07),
    ("oatmeal crisp box", S.oatmeal_crisp_box, 0.14),
]
# the paper's Tables I and II: XOY (rad), XOZ (mm)
PAPER = {
    "spray bottle": ("0.108467", "2.185", "Table I"),
    "Ikea cup": ("0.797198", "0.4709", "Table I"),
    "sport water bottle": ("0.0446418", "0.01", "Table I"),
    "oatmeal crisp box": ("0.000365332", "1.56499", "Table I"),
    "beer bottle": ("0.0176721", "0.36314", "Table II"),
    "mayonnaise jar": ("0.326855", "0.00208144", "Table II"),
}


def clouds_for_timing(poses_per_object: int = 3):
    """(label, points, T_world_sensor) for every timing object at a few seeded poses."""
    rng = np.random.default_rng(0)
    out = []
    for name, make, height in TIMING_OBJECTS:
        for k in range(poses_per_object):
            yaw, elevation, azimuth = rng.uniform(0, 2 * np.pi), rng.uniform(20, 50), rng.uniform(-40, 40)
            scene = S.Scene([S.on_table(make(), TABLE, yaw_rad=yaw)], TABLE)
            points, T = S.render(scene, S.orbit_pose((0, 0, TABLE + height), 0.5, elevation, azimuth), seed=k)
            out.append((name, points, T))
    return out


def clouds_heldout(count: int):
    """(name, points, T_world_sensor): the first-view cloud of each of the first ``count`` procedural
    held-out objects, placed and ray-cast by the offline bench's evaluator (pose seed = index)."""
    from zgrasp.bench.offline import Evaluator

    ev = Evaluator()
    out = []
    for index in range(count):
        name = f"proc-heldout-{index:04d}"
        _, _, world_mesh = ev.place(name, index)
        points, T = ev.cloud([*ev.table_meshes(), world_mesh], ev.survey_pose(), index, 0)
        out.append((name, points, T))
    return out


def heldout_section(params: PlannerParams) -> str:
    """Per planner on the held-out clouds: p50 total, ratio to the floor, ranked grasps per plan."""
    clouds = clouds_heldout(HELDOUT)
    rows, _, ranked, floors = time_plans(clouds, params)
    floor = float(np.median(floors))
    lines = [f"Procedural held-out clouds: {len(clouds)} first views (`proc-heldout-0000`..) x {RUNS} runs, "
             f"floor p50 {floor:.3f} ms:", "", "| planner | p50 total (ms) | p90 total (ms) | p50 / floor | "
             "ranked grasps per plan (median, min) |", "|---|---:|---:|---:|---|"]
    for name in PLANNERS:
        totals = [r["total"] for r in rows[name]]
        lines.append(f"| {name} | {pct(totals, 50):.2f} | {pct(totals, 90):.2f} | **{pct(totals, 50) / floor:.1f}x** "
                     f"| {np.median(ranked[name]):.0f}, {min(ranked[name])} |")
    return "\n".join([*lines, "", ratio_line(rows)])


def floor_ms(points: np.ndarray, T: np.ndarray, runs: int) -> float:
    """p50 of one vectorised pass over the cloud: ``np.isfinite`` of every coordinate and the rigid
    transform of every point (float32, BLAS matrix multiply)."""
    flat = points.reshape(-1, 3)
    R, t = T[:3, :3].astype(np.float32), T[:3, 3].astype(np.float32)
    times = []
    for _ in range(runs + 1):
        t0 = time.perf_counter()
        np.isfinite(flat)
        flat @ R.T + t
        times.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(times[1:]))


def time_plans(clouds, params: PlannerParams):
    """Per planner: per-step timings of every run, the kinds planned and the ranked grasps per plan;
    and the floor per cloud. The planners alternate run by run on each cloud."""
    rows = {name: [] for name in PLANNERS}
    kinds = {name: {} for name in PLANNERS}
    ranked = {name: [] for name in PLANNERS}
    floors = []
    for label, points, T in clouds:
        for name in PLANNERS:
            REGISTRY[name](points, T, params, 0, 0)  # warm-up
        last = {}
        for _ in range(RUNS):
            for name in PLANNERS:
                last[name] = REGISTRY[name](points, T, params, 0, 0)
                rows[name].append(last[name].timing_ms)
        for name in PLANNERS:
            kinds[name].setdefault(label, []).append(last[name].kind)
            ranked[name].append(len(last[name].ranked_grasps))
        floors.append(floor_ms(points, T, RUNS))
    return rows, kinds, ranked, floors


def pct(values, q) -> float:
    return float(np.percentile(values, q)) if len(values) else float("nan")


def timing_table(name: str, rows, floors, n_clouds, ranked) -> str:
    lines = [f"`{name}`: planning time per step, {n_clouds} clouds of 640x480 x {RUNS} runs (ms; a step a plan "
             f"skips counts 0), ranked grasps per plan: median {np.median(ranked):.0f}, min {min(ranked)}:", "",
             "| step | p50 | p90 |", "|---|---:|---:|"]
    for step in (*STEPS, "total"):
        values = [r.get(step, 0.0) for r in rows]
        lines.append(f"| {step} | {pct(values, 50):.3f} | {pct(values, 90):.3f} |")
    total = pct([r["total"] for r in rows], 50)
    floor = float(np.median(floors))
    lines += [f"| floor: isfinite + transform of every point | {floor:.3f} | {pct(floors, 90):.3f} |", "",
              f"p50 total / p50 floor = **{total / floor:.1f}x** (goal <= 4x with top-k >= 5)"]
    return "\n".join(lines)


def ratio_line(rows) -> str:
    """The default planner's p50 over the paper's, measured in the same run."""
    a, b = (pct([r["total"] for r in rows[n]], 50) for n in PLANNERS)
    return f"p50 `{PLANNERS[0]}` / p50 `{PLANNERS[1]}` = **{a / b:.2f}x** (same clouds, same run)"


def per_object_table(rows, kinds) -> str:
    lines = ["| object | plans | p50 total (ms) | p90 total (ms) | outcome per pose |", "|---|---:|---:|---:|---|"]
    per_cloud = len(rows) // sum(len(k) for k in kinds.values())
    i = 0
    for name, outcome in kinds.items():
        n = len(outcome) * per_cloud
        totals = [r["total"] for r in rows[i:i + n]]
        i += n
        lines.append(f"| {name} | {n} | {pct(totals, 50):.2f} | {pct(totals, 90):.2f} | {', '.join(outcome)} |")
    return "\n".join(lines)


def paper_object_plan(name: str, params: PlannerParams):
    """Plan for one of the paper's objects at a seeded pose, taking the second view if asked."""
    make = S.PAPER_OBJECTS[name]
    rng = np.random.default_rng(len(name))  # a fixed pose per object
    yaw = rng.uniform(0, 2 * np.pi) if name in ("spray bottle", "sport water bottle") else np.radians(20)
    if name == "Ikea cup":
        yaw = np.radians(90)  # handle away from the camera, as in the paper's Fig. 13
    scene = S.Scene([S.on_table(make(), TABLE, yaw_rad=yaw)], TABLE)
    height = 0.5 * (scene.objects[0].bounds[1][2] - TABLE)
    points, T = S.render(scene, S.orbit_pose((0, 0, TABLE + height), 0.55, 30, 0), seed=1)
    result, views = plan(points, T, params), 1
    if result.kind == "next_view":
        points, T = S.render(scene, result.next_view.T_world_sensor, seed=2)
        result, views = plan(points, T, params, view_index=1), 2
    return result, views


def table_one(params: PlannerParams) -> str:
    lines = ["Table-I-style force balance for our versions of the paper's objects (ray-cast, noisy):", "",
             "| object | views | ours XOY (rad) | ours XOZ (mm) | width (mm) | paper XOY (rad) | paper XOZ (mm) |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for name in S.PAPER_OBJECTS:
        result, views = paper_object_plan(name, params)
        xoy, xoz, source = PAPER[name]
        if result.grasp is None:
            lines.append(f"| {name} | {views} | - | - | - ({result.kind}: {result.reason[:60]}) | {xoy} | {xoz} |")
            continue
        g = result.grasp
        lines.append(f"| {name} | {views} | {g.xoy_angle_rad:.6f} | {g.xoz_diff_m * 1000:.4f} | {g.width_m * 1000:.1f} "
                     f"| {xoy} | {xoz} ({source}) |")
    return "\n".join(lines)


def cli_section() -> str:
    """``grasp plan`` in a fresh process: wall time, the planner's own time, and what the rest costs."""
    from zgrasp.services.planner.sample import sample_cloud

    walls, plans = [], []
    with tempfile.TemporaryDirectory() as tmp:
        cloud = Path(tmp) / "cloud.npz"
        points, T = sample_cloud(seed=0)
        np.savez(cloud, points=points, T_world_sensor=T)
        for _ in range(CLI_RUNS):
            t0 = time.perf_counter()
            out = subprocess.run([sys.executable, "-m", "zgrasp.cli", "plan", str(cloud), "--json"], cwd=tmp,
                                 capture_output=True, text=True, check=True)
            walls.append(time.perf_counter() - t0)
            plans.append(json.loads(out.stdout)["timing_ms"]["total"] / 1e3)
    wall, planning = float(np.median(walls)), float(np.median(plans))
    return (f"`grasp plan cloud.npz --json` (a fresh process, {CLI_RUNS} runs, the sample cloud): wall p50 "
            f"{wall:.3f} s, planning p50 {planning:.3f} s, **start-up and imports {wall - planning:.3f} s**.")


def machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (f"Machine: {platform.machine()}, {os.cpu_count()} cores (load average {load:.1f} at start), Python "
            f"{platform.python_version()}, numpy {np.__version__}, OPENBLAS_NUM_THREADS="
            f"{os.environ.get('OPENBLAS_NUM_THREADS')}. Command: `make bench` "
            f"(`.venv/bin/python bench/bench_planner.py`).")


def main() -> int:
    params = load_planner_params()
    clouds = clouds_for_timing()
    rows, kinds, ranked, floors = time_plans(clouds, params)
    parts = ["# Planner benchmark", machine()]
    for name in PLANNERS:
        parts += [timing_table(name, rows[name], floors, len(clouds), ranked[name]), per_object_table(rows[name], kinds[name])]
    parts.append(ratio_line(rows))
    if HELDOUT:
        parts.append(heldout_section(params))
    if CLI_RUNS:
        parts.append(cli_section())
    report = "\n\n".join([*parts, table_one(params)]) + "\n"
    print(report)
    write_report(RESULTS, report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
