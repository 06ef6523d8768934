"""Stack start-up: time from `grasp up` (all processes spawned at once) to the first accepted episode.

Per sim depth renderer (``depth_renderer``; ``BENCH_STARTUP_RENDERERS``, default ``raycast,sapien``,
each through a copy of the parameter files in ``ZGRASP_CONFIG_DIR``): cold, an empty state
directory (``ZGRASP_STATE_DIR``: Mesa's shader cache, generated URDF, convex hulls); warm, the same
directory again, now filled by the cold run. Each start pays for its own zygote (``zgrasp/prefork.py``:
the process that imports the services' modules once and forks them), as a fresh ``grasp up`` does;
beside them, the warm ray-cast start once more with every service a fresh process
(``ZGRASP_PREFORK=0``, as before the zygote). Each start prints the stack's progress lines. Writes
bench/out/startup.md (bench/results/ with UPDATE_REFERENCE=1).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

from zgrasp.common.config import CONFIG_ENV
from zgrasp.common.messages import EpisodeRequest
from zgrasp.episode import run_episode
from zgrasp.prefork import PREFORK_ENV, close_zygotes
from zgrasp.services.sim.params import config_copy_with_sim
from zgrasp.services.sim.render_env import STATE_DIR_ENV
from zgrasp.stack import Stack, free_loopback_endpoint

from report_path import report_path, write_report  # bench/, beside this script

OUT = report_path("startup.md")
OBJECT, SEED = "box", 0
READY_TIMEOUT_S = 600.0
RENDERERS = os.environ.get("BENCH_STARTUP_RENDERERS", "raycast,sapien").split(",")


def first_episode(state_dir: Path, runs_dir: Path, config_dir: Path, robot: str,
                  prefork: bool = True) -> tuple[float, float, bool]:
    """(seconds to every service up, seconds to the first episode's result, its success)."""
    env = {STATE_DIR_ENV: str(state_dir), "MESA_SHADER_CACHE_DIR": str(state_dir / "mesa"), CONFIG_ENV: str(config_dir),
           PREFORK_ENV: "1" if prefork else "0"}
    t0 = time.monotonic()
    stack = Stack(robot=robot, router=free_loopback_endpoint(), runs_dir=runs_dir, extra_env=env, log=sys.stdout)
    try:
        stack.start(READY_TIMEOUT_S)
        ready = time.monotonic() - t0
        result = run_episode(EpisodeRequest(object=OBJECT, seed=SEED), robot, stack.router)
        return ready, time.monotonic() - t0, result.success
    finally:
        stack.stop()
        close_zygotes()


def main() -> int:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for renderer in RENDERERS:
            base = Path(tmp) / renderer
            config = config_copy_with_sim(base / "config", depth_renderer=renderer)
            starts = [("cold (empty state directory)", True), ("warm (the same directory again)", True)]
            if renderer == "raycast":
                starts.append(("warm, every service a fresh process (`ZGRASP_PREFORK=0`)", False))
            for label, prefork in starts:
                ready, first, ok = first_episode(base / "state", base / "runs", config, f"up{os.getpid()}", prefork)
                load = os.getloadavg()[0]
                rows.append(f"| `{renderer}` | {label} | {ready:.1f} | {first:.1f} | {'yes' if ok else 'no'} | {load:.1f} |")
    text = "\n".join([f"Stack start-up, `{OBJECT}` seed {SEED}, on {os.cpu_count()} cores", "",
                      "| sim depth renderer | start | all services up s | first episode result s | accepted | load average |",
                      "|---|---|---|---|---|---|", *rows])
    print(text)
    write_report(OUT, f"# bench_startup\n\nCommand: `.venv/bin/python bench/bench_startup.py`\n\n{text}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
