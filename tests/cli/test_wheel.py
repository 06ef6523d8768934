"""The wheel on its own: built from the working tree, installed into a fresh venv, run where no
repository file is around. Its dependencies come from this venv (a path entry added after the
install), so nothing is downloaded but the build backend."""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from zgrasp.services.planner.sample import sample_cloud

from .conftest import REPO

PLAN_KINDS = {"grasp", "next_view", "no_grasp"}
WHERE_FROM = ("import json, zgrasp.common.config as c, zgrasp.services, zgrasp; "
              "print(json.dumps([c.__file__, zgrasp.services.__path__[0], zgrasp.__file__, str(c.CONFIG_DIR)]))")
TOP_LEVEL_OF = ("import json, pathlib, sys; site = pathlib.Path(sys.argv[1]); "
                "print(json.dumps(sorted(p.name for p in site.iterdir() if p.is_dir() and (p / '__init__.py').exists())))")


def copy_source_tree(dest: Path) -> None:
    """The files a fresh clone would have plus the ones not committed yet (links kept as links)."""
    listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=REPO,
                            capture_output=True, check=True).stdout.decode().split("\0")
    for name in filter(None, listed):
        src, dst = REPO / name, dest / name
        if not src.exists() and not src.is_symlink():
            continue  # deleted in the working tree, not yet committed
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst, follow_symlinks=False)


def run(*cmd: str | Path, cwd: Path, timeout_s: float = 180.0) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "ZGRASP_CONFIG_DIR", "VIRTUAL_ENV")}
    out = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout_s)
    assert out.returncode == 0, f"{cmd} failed:\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}"
    return out


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    if not (REPO / ".git").exists():
        pytest.skip("not a git checkout: no tree to build the wheel from")
    root = tmp_path_factory.mktemp("wheel")
    copy_source_tree(root / "src")
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", root / "dist", root / "src", cwd=root)
    (wheel,) = (root / "dist").glob("zgrasp-*.whl")
    venv = root / "venv"
    run(sys.executable, "-m", "venv", "--without-pip", venv, cwd=root)
    run(sys.executable, "-m", "pip", "--python", venv / "bin" / "python", "install", "-q", "--no-deps", "--no-index",
        wheel, cwd=root)
    (site_dir,) = (venv / "lib").glob("python3*/site-packages")
    (site_dir / "zz_dependencies.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    return venv


@pytest.fixture()
def elsewhere(tmp_path) -> Path:
    """An empty directory with one test cloud in it."""
    points, T = sample_cloud(seed=0)
    np.savez(tmp_path / "cloud.npz", points=points, T_world_sensor=T)
    return tmp_path


def test_wheel_imports_only_itself_and_its_packaged_config(installed, elsewhere):
    paths = json.loads(run(installed / "bin" / "python", "-c", WHERE_FROM, cwd=elsewhere).stdout)
    for path in paths:
        assert Path(path).resolve().is_relative_to(installed.resolve()), f"{path} is not from the installed wheel"
    config_dir = Path(paths[-1])
    assert sorted(p.name for p in config_dir.glob("*.toml")) == sorted(p.name for p in (REPO / "config").glob("*.toml"))


def test_wheel_installs_one_top_level_package(installed, elsewhere):
    """No generic names (`common`, `services`) in site-packages: everything lives under `zgrasp`."""
    (site_dir,) = (installed / "lib").glob("python3*/site-packages")
    assert json.loads(run(installed / "bin" / "python", "-c", TOP_LEVEL_OF, site_dir, cwd=elsewhere).stdout) == ["zgrasp"]
    for generic in ("common", "services"):
        out = subprocess.run([installed / "bin" / "python", "-c", f"import {generic}"], cwd=elsewhere,
                             capture_output=True, text=True, env={"PATH": os.environ["PATH"]})
        assert out.returncode != 0 and "ModuleNotFoundError" in out.stderr


def test_wheel_grasp_plan_works_with_no_repository_around(installed, elsewhere):
    out = run(installed / "bin" / "grasp", "plan", "cloud.npz", "--json", cwd=elsewhere)
    plan = json.loads(out.stdout)
    assert plan["kind"] in PLAN_KINDS and plan["timing_ms"]["total"] > 0


def test_wheel_knows_its_version(installed, elsewhere):
    expected = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"]
    assert run(installed / "bin" / "grasp", "--version", cwd=elsewhere).stdout.strip() == f"grasp (zgrasp) {expected}"


def test_wheel_runs_the_readme_python_example(installed, elsewhere):
    """The README's `from zgrasp import plan` example, with the installed wheel and no repository around."""
    import re

    block = re.search(r"## Python API.*?```python\n(.*?)```", (REPO / "README.md").read_text(), re.S)
    assert block, "README has no '## Python API' section with a python block"
    out = run(installed / "bin" / "python", "-c", block.group(1), cwd=elsewhere)
    assert out.stdout.split()[0] in PLAN_KINDS
