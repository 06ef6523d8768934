"""Benchmark of the simulated world: depth frame time and first frame per depth renderer, physics real-time factor, start-up.

Run from the repository root: ``python bench/bench_sim.py``; prints a markdown table and writes
``bench/out/sim.md`` (``bench/results/`` with UPDATE_REFERENCE=1).
"""

from __future__ import annotations

import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from report_path import report_path, write_report  # noqa: E402  (bench/, beside this script)

OUT = report_path("sim.md")

FRAMES = 20
RENDERERS = ("sapien", "raycast")


def _median_ms(fn, n: int = FRAMES) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1000 * statistics.median(times)


def main() -> int:
    t_import = time.perf_counter()
    from zgrasp.services.sim.params import load_sim_params
    from zgrasp.services.sim.scripted import scripted_grasp
    from zgrasp.services.sim.world import SimWorld
    import_s = time.perf_counter() - t_import

    rows = []
    params = load_sim_params()
    rows.append(("import sapien + sim modules", f"{import_s:.2f} s", ""))
    worlds = {}
    for renderer in RENDERERS:
        p = load_sim_params(overrides={"depth_renderer": renderer})
        t0 = time.perf_counter()
        world = SimWorld(p)
        startup_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        world.capture()
        first_s = time.perf_counter() - t0
        rows.append((f"`{renderer}`: scene start-up (table, UR5 URDF, gripper, camera)", f"{startup_s:.2f} s", ""))
        rows.append((f"`{renderer}`: first depth frame of the process", f"{first_s:.2f} s",
                     "pipeline build, paid once per process" if renderer == "sapien" else "no pipeline"))
        worlds[renderer] = world

    world = worlds[params.depth_renderer]
    t0 = time.perf_counter()
    world.reset("mug", seed=1)
    rows.append(("scene reset (object swap + settle), mug", f"{1000 * (time.perf_counter() - t0):.0f} ms", ""))
    for name in ("spray_bottle", "box"):
        world.reset(name, seed=1)
    t0 = time.perf_counter()
    world.reset("box", seed=2)
    rows.append(("scene reset, box", f"{1000 * (time.perf_counter() - t0):.0f} ms", ""))

    def depth_rows(w, label, goal_ms):
        w.capture()
        full = _median_ms(w.capture)
        render = _median_ms(w.render_depth_true)
        verdict = "ok" if full <= goal_ms else "over"
        rows.append((f"depth frame {label} (render + noise, median of {FRAMES})", f"{full:.1f} ms",
                     f"goal <= {goal_ms} ms: {verdict}"))
        rows.append((f"  of which render + read-back {label}", f"{render:.1f} ms", ""))

    for renderer, w in worlds.items():
        w.reset("box", seed=2)
        depth_rows(w, f"640x480 `{renderer}`", 60)
        small = SimWorld(load_sim_params(overrides={"camera_width_px": 320, "camera_height_px": 240,
                                                    "depth_renderer": renderer}))
        small.reset("box", seed=2)
        depth_rows(small, f"320x240 `{renderer}`", 15)

    # physics real-time factor with the arm moving (a 10 s joint-space sweep, no rendering)
    phys = SimWorld(params, render=False)
    q0 = phys.arm_qpos()
    t = np.linspace(0.0, 10.0, 1001)
    amp = np.array([0.8, 0.4, 0.5, 0.6, 0.8, 1.0])
    traj = q0 + amp * 0.5 * (1 - np.cos(2 * np.pi * t / 10.0))[:, None]
    t0 = time.perf_counter()
    r = phys.execute(t, traj)
    wall = time.perf_counter() - t0
    rtf = r.duration_s / wall
    rows.append((f"physics real-time factor, arm moving ({params.physics_hz:.0f} Hz, {r.duration_s:.1f} s sim)",
                 f"{rtf:.0f}x", f"goal >= 10x: {'ok' if rtf >= 10 else 'under'}"))
    step_us = 1e6 * wall / (r.duration_s * params.physics_hz)
    rows.append(("  per physics step (PD + gravity compensation + step)", f"{step_us:.0f} us", ""))

    # a whole hand-placed grasp cycle with an object in the hand (approach, close, lift, 2 s hold, verdict)
    phys.reset("beer_bottle", seed=3)
    t0 = time.perf_counter()
    sim0 = phys.sim_time_s
    out = scripted_grasp(phys)
    wall = time.perf_counter() - t0
    rows.append(("hand-placed grasp cycle, beer bottle", f"{wall:.2f} s wall / {phys.sim_time_s - sim0:.1f} s sim",
                 f"held: {out.verdict.held}"))

    lines = ["# Simulated world benchmark (services/sim)", "",
             f"Machine: {platform.processor() or platform.machine()}, {platform.system()} {platform.release()}; "
             f"depth renderers: `raycast` (open3d/Embree on the CPU) and `sapien` (`{params.render_shader}` shader, "
             f"Vulkan); default `{params.depth_renderer}`; physics {params.physics_hz:.0f} Hz.", "",
             "| measure | value | note |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    text = "\n".join(lines) + "\n"
    print(text)
    write_report(OUT, text)
    return 0  # report, never fail `make bench` on a slow machine


if __name__ == "__main__":
    sys.exit(main())
