"""No work at import time: importing the sim's modules leaves the process environment and the disk
alone; starting a rendering world is what points Mesa's shader cache at the state directory."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

PROBE = r"""
import json, os, pkgutil, importlib, sys
import zgrasp.services.sim
names = sorted(m.name for m in pkgutil.walk_packages(zgrasp.services.sim.__path__, "zgrasp.services.sim."))
for name in names:
    importlib.import_module(name)
seen = {"modules": names, "after_import": os.environ.get("MESA_SHADER_CACHE_DIR")}
if "--start-world" in sys.argv:
    from zgrasp.services.sim.world import SimWorld
    SimWorld(render=True)
    seen["after_world"] = os.environ.get("MESA_SHADER_CACHE_DIR")
print(json.dumps(seen))
"""


def probe(tmp_path, *flags: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "MESA_SHADER_CACHE_DIR"}
    env |= {"HOME": str(tmp_path / "home"), "ZGRASP_STATE_DIR": str(tmp_path / "state")}
    out = subprocess.run([sys.executable, "-c", PROBE, *flags], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.splitlines()[-1])


def test_importing_the_sim_changes_nothing(tmp_path):
    seen = probe(tmp_path)
    assert "zgrasp.services.sim.world" in seen["modules"] and "zgrasp.services.sim.scene" in seen["modules"]
    assert seen["after_import"] is None
    assert not (tmp_path / "state").exists() and not (tmp_path / "home").exists()


@pytest.mark.timeout(300)
def test_a_rendering_world_sets_the_shader_cache_at_start(tmp_path):
    seen = probe(tmp_path, "--start-world")
    assert seen["after_import"] is None
    assert seen["after_world"] == str(tmp_path / "state" / "mesa")
    assert (tmp_path / "state" / "mesa").is_dir()
