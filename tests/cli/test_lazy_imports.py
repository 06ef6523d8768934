"""``grasp plan`` loads only what planning needs: no transport, viewer, simulator or mesh stack."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from zgrasp.services.planner.sample import sample_cloud

NOT_FOR_PLANNING = {"zenoh", "rerun", "open3d", "sapien", "matplotlib", "trimesh", "coacd", "pyarrow"}
PROBE = """
import contextlib, io, json, sys
from zgrasp.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    rc = main(sys.argv[1:])
print(json.dumps({"rc": rc, "modules": sorted(sys.modules)}))
"""


def loaded_modules(*args: str) -> set[str]:
    """Every module (full dotted names) the ``grasp`` command ``args`` loaded."""
    out = subprocess.run([sys.executable, "-c", PROBE, *args], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    seen = json.loads(out.stdout.splitlines()[-1])
    assert seen["rc"] == 0
    return set(seen["modules"])


def loaded_by(*args: str) -> set[str]:
    """The top-level packages the ``grasp`` command ``args`` loaded."""
    return {m.split(".")[0] for m in loaded_modules(*args)}


def test_grasp_plan_imports_nothing_it_does_not_use(tmp_path):
    points, T = sample_cloud(seed=0)
    np.savez(tmp_path / "cloud.npz", points=points, T_world_sensor=T)
    modules = loaded_modules("plan", str(tmp_path / "cloud.npz"), "--json")
    assert {m.split(".")[0] for m in modules} & NOT_FOR_PLANNING == set()
    # the wire's message models (pydantic schemas built at import) and scipy.ndimage are not needed
    assert not any(m.startswith(("zgrasp.common.messages", "scipy.ndimage")) for m in modules)


def test_version_and_help_import_no_library_at_all():
    heavy = NOT_FOR_PLANNING | {"numpy", "scipy", "pydantic"}
    assert loaded_by("--version") & heavy == set()
    assert loaded_by("--help") & heavy == set()
